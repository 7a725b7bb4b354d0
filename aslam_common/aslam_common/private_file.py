"""Secrets on disk (link keys, bridge tokens): regular files readable by their owner only.

Whoever reads such a file can impersonate its owner, so a file whose mode lets the group or
others read (or write) it is refused with the command that fixes it, rather than used.
"""

import os
import pathlib
import stat

PRIVATE_MODES = (0o600, 0o400)


class PrivateFileError(ValueError):
    """A secret file that cannot be used; the message is one line naming the file."""


def mode_problem(path, mode, what):
    """Return the refusal line for a permission mode, or None if it is 0600 or 0400."""
    bits = stat.S_IMODE(mode)
    if bits in PRIVATE_MODES:
        return None
    return f'{path} has mode {bits:04o}; a {what} must be 0600 or 0400 (run: chmod 600 {path})'


def check_private_mode(path, what, error=PrivateFileError):
    """Raise error (one line) unless path is an existing file with mode 0600 or 0400."""
    path = pathlib.Path(path).expanduser()
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise error(f'cannot read {path} ({exc.strerror})') from None
    problem = mode_problem(path, mode, what)
    if problem:
        raise error(problem)


def read_private_file(path, what, max_bytes=4096, error=PrivateFileError):
    """Return up to max_bytes of path; error (one line, never the content) if unusable.

    The mode is checked on the file actually opened (fstat), not on a name a later swap could
    point elsewhere.
    """
    path = pathlib.Path(path).expanduser()
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError as exc:
        raise error(f'cannot read {path} ({exc.strerror})') from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise error(f'{path} is not a regular file')
    with os.fdopen(fd, 'rb') as f:
        problem = mode_problem(path, st.st_mode, what)
        if problem:
            raise error(problem)
        return f.read(max_bytes)
