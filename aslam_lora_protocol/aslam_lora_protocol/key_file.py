"""The long-term link key on disk: raw bytes (>= 16), readable and writable by its owner only.

Whoever reads the key can impersonate the host to the base, so a key file whose mode lets
the group or others read (or write) it is refused, with the command that fixes it, rather
than used. ``create_key_file`` makes new keys 0600 from the OS CSPRNG.
"""

import os
import pathlib
import secrets
import stat

MIN_KEY_BYTES = 16
KEY_BYTES = 32
MAX_KEY_BYTES = 4096
PRIVATE_MODES = (0o600, 0o400)


class KeyFileError(ValueError):
    """A key file that cannot be used; the message is one line naming the file."""


def _mode_problem(path, mode):
    """Return the refusal message for a permission mode, or None if it is private."""
    bits = stat.S_IMODE(mode)
    if bits in PRIVATE_MODES:
        return None
    return (f'{path} has mode {bits:04o}; a link key must be 0600 or 0400 '
            f'(run: chmod 600 {path})')


def check_key_file_mode(path):
    """Raise KeyFileError unless path (an existing file) has mode 0600 or 0400."""
    path = pathlib.Path(path).expanduser()
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise KeyFileError(f'cannot read {path} ({exc.strerror})') from None
    problem = _mode_problem(path, mode)
    if problem:
        raise KeyFileError(problem)


def read_key_file(path):
    """Return the key bytes in path; KeyFileError (one line, never the key) if unusable."""
    path = pathlib.Path(path).expanduser()
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError as exc:
        raise KeyFileError(f'cannot read {path} ({exc.strerror})') from None
    st = os.fstat(fd)                      # the file actually opened, not a later swap
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise KeyFileError(f'{path} is not a regular file')
    with os.fdopen(fd, 'rb') as f:
        problem = _mode_problem(path, st.st_mode)
        if problem:
            raise KeyFileError(problem)
        key = f.read(MAX_KEY_BYTES)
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
