"""Key files: only 0600 / 0400 are read; the refusal is one line with the chmod that fixes it."""

import os
import stat

import pytest

from aslam_lora_protocol.key_file import (
    KeyFileError,
    check_key_file_mode,
    create_key_file,
    read_key_file,
)

KEY = bytes(range(32))


def key_file(tmp_path, mode, data=KEY):
    path = tmp_path / 'lora.key'
    path.write_bytes(data)
    path.chmod(mode)
    return path


@pytest.mark.parametrize('mode', [0o600, 0o400])
def test_private_modes_are_read(tmp_path, mode):
    path = key_file(tmp_path, mode)
    assert read_key_file(path) == KEY
    check_key_file_mode(path)


@pytest.mark.parametrize('mode', [0o644, 0o666, 0o640, 0o604, 0o700, 0o660])
def test_other_modes_are_refused_with_the_fix(tmp_path, mode):
    path = key_file(tmp_path, mode)
    for call in (read_key_file, check_key_file_mode):
        with pytest.raises(KeyFileError) as info:
            call(path)
        text = str(info.value)
        assert '\n' not in text and f'chmod 600 {path}' in text and f'{mode:04o}' in text
        assert KEY.hex() not in text


def test_short_missing_and_directory_are_refused(tmp_path):
    with pytest.raises(KeyFileError, match='8 bytes'):
        read_key_file(key_file(tmp_path, 0o600, b'x' * 8))
    with pytest.raises(KeyFileError, match='cannot read'):
        read_key_file(tmp_path / 'absent.key')
    (tmp_path / 'dir').mkdir(mode=0o700)
    with pytest.raises(KeyFileError):
        read_key_file(tmp_path / 'dir')


def test_created_keys_are_0600_whatever_the_umask(tmp_path):
    old = os.umask(0)
    try:
        path = create_key_file(tmp_path / 'new' / 'lora.key')
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    key = read_key_file(path)
    assert len(key) == 32 and key != read_key_file(create_key_file(tmp_path / 'other.key'))
    with pytest.raises(FileExistsError):
        create_key_file(path)
