"""Secret files: only 0600 / 0400 regular files are read; every refusal is one line."""

import os

import pytest

from aslam_common.private_file import PrivateFileError, check_private_mode, read_private_file


def _file(tmp_path, mode, data=b'secret-bytes'):
    path = tmp_path / 'secret'
    path.write_bytes(data)
    os.chmod(path, mode)
    return path


@pytest.mark.parametrize('mode', [0o600, 0o400])
def test_owner_only_files_are_read(tmp_path, mode):
    path = _file(tmp_path, mode)
    assert read_private_file(path, 'secret') == b'secret-bytes'
    check_private_mode(path, 'secret')


@pytest.mark.parametrize('mode', [0o644, 0o666, 0o640, 0o604, 0o700])
def test_other_modes_are_refused_with_the_fix(tmp_path, mode):
    path = _file(tmp_path, mode)
    for call in (read_private_file, check_private_mode):
        with pytest.raises(PrivateFileError) as info:
            call(path, 'token file')
        line = str(info.value)
        assert '\n' not in line and f'chmod 600 {path}' in line and 'token file' in line
        assert 'secret-bytes' not in line


def test_missing_and_directory_are_refused(tmp_path):
    with pytest.raises(PrivateFileError, match='cannot read'):
        read_private_file(tmp_path / 'absent', 'secret')
    (tmp_path / 'dir').mkdir(mode=0o700)
    with pytest.raises(PrivateFileError, match='not a regular file'):
        read_private_file(tmp_path / 'dir', 'secret')


def test_the_error_class_is_the_callers(tmp_path):
    class LinkKeyError(PrivateFileError):
        pass

    with pytest.raises(LinkKeyError):
        read_private_file(_file(tmp_path, 0o644), 'key', error=LinkKeyError)
