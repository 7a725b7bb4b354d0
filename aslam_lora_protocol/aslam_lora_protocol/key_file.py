"""The long-term link key on disk: raw bytes (>= 16), readable and writable by its owner only.

Whoever reads the key can impersonate the host to the base, so a key file whose mode lets
the group or others read (or write) it is refused, with the command that fixes it, rather
than used (aslam_common.private_file). ``create_key_file`` makes new keys 0600 from the OS
CSPRNG.
"""

import os
import pathlib
import secrets

from aslam_common.private_file import PrivateFileError, check_private_mode, read_private_file

MIN_KEY_BYTES = 16
KEY_BYTES = 32
MAX_KEY_BYTES = 4096


class KeyFileError(PrivateFileError):
    """A key file that cannot be used; the message is one line naming the file."""


def check_key_file_mode(path):
    """Raise KeyFileError unless path (an existing file) has mode 0600 or 0400."""
    check_private_mode(path, 'link key', error=KeyFileError)


def read_key_file(path):
    """Return the key bytes in path; KeyFileError (one line, never the key) if unusable."""
    path = pathlib.Path(path).expanduser()
    key = read_private_file(path, 'link key', MAX_KEY_BYTES, error=KeyFileError)
    if len(key) < MIN_KEY_BYTES:
        raise KeyFileError(f'{path} holds {len(key)} bytes, need >= {MIN_KEY_BYTES}')
    return key


def create_key_file(path, nbytes=KEY_BYTES):
    """Write a new random key to path (mode 0600, parent 0700 if made); never overwrite."""
    path = pathlib.Path(path).expanduser()
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'wb') as f:
        os.fchmod(f.fileno(), 0o600)       # whatever the umask
        f.write(secrets.token_bytes(nbytes))
    return path
