"""ros2msg schema text and RIHS01 type hash of any installed message type.

The text is built from the installed interface files exactly the way rosbag2's
LocalMessageDefinitionSource builds it (and so what ``ros2 bag record`` puts in MCAP schemas and
foxglove_bridge advertises): the root ``.msg`` text, then every dependency once, depth first in
sorted order, each after a line of 80 ``=`` and ``MSG: pkg/Name``. Types with no ``.msg`` fall
back to ``.idl`` (``IDL:`` sections). The hash comes from the ``.json`` type description that
rosidl installs beside the ``.msg``.
"""

from dataclasses import dataclass
import functools
import json
import os
import pathlib
import re

SEPARATOR = '=' * 80 + '\n'
PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'})
_IDENT = r'([A-Za-z][A-Za-z0-9_]*)'
_NAME = re.compile(rf'^{_IDENT}/(?:{_IDENT}/)?{_IDENT}$')
_IDL_INCLUDE = re.compile(r'^#include\s+["<]([A-Za-z0-9_/]+)\.idl[">]', re.MULTILINE)


@dataclass(frozen=True)
class MessageDefinition:
    """Schema of one message type: encoding is 'ros2msg', 'ros2idl' or '' when not found."""

    type_name: str
    encoding: str
    text: str
    type_hash: str = ''


def split_type_name(type_name):
    """Return (package, namespace, name) for 'pkg/msg/Name' or 'pkg/Name' (namespace 'msg')."""
    match = _NAME.match(type_name.strip())
    if not match:
        raise ValueError(f'not a ROS interface type name: {type_name!r}')
    package, namespace, name = match.groups()
    return package, namespace or 'msg', name


def full_type_name(type_name):
    """Normalise 'pkg/Name' to 'pkg/msg/Name'."""
    package, namespace, name = split_type_name(type_name)
    return f'{package}/{namespace}/{name}'


@functools.lru_cache(maxsize=256)
def share_directory(package):
    """Return the installed share/<package> directory (ament index first, then the prefixes)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            return pathlib.Path(get_package_share_directory(package))
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = pathlib.Path(prefix) / 'share' / package
        if prefix and candidate.is_dir():
            return candidate
    return None


def _interface_file(type_name, extension):
    package, namespace, name = split_type_name(type_name)
    share = share_directory(package)
    if share is None:
        return None
    path = share / namespace / f'{name}{extension}'
    return path if path.is_file() else None


def msg_dependencies(text, package):
    """Return the sorted set of message types a .msg text refers to (relative names resolved)."""
    deps = set()
    for line in text.splitlines():
        tokens = line.split('#', 1)[0].split()
        if len(tokens) < 2:
            continue
        base = re.split(r'[\[<]', tokens[0], maxsplit=1)[0]
        if not base or base in PRIMITIVES:
            continue
        deps.add(base if '/' in base else f'{package}/{base}')
    return sorted(deps)


def _full_text(root, extension, tag, dependencies):
    seen = set()

    def append(type_name, depth):
        if depth <= 0:
            raise ValueError(f'message definition of {root} nests too deeply')
        path = _interface_file(type_name, extension)
        if path is None:
            raise FileNotFoundError(type_name)
        text = path.read_text(encoding='utf-8')
        out = text
        for dep in dependencies(text, split_type_name(type_name)[0]):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + SEPARATOR + f'{tag}: {dep}\n' + append(dep, depth - 1)
        return out

    return append(root, 50)


def type_hash(type_name):
    """Return the RIHS01 hash rosidl recorded for type_name, or '' if not installed."""
    full = full_type_name(type_name)
    path = _interface_file(type_name, '.json')
    if path is None:
        return ''
    try:
        hashes = json.loads(path.read_text(encoding='utf-8')).get('type_hashes', [])
    except (OSError, ValueError):
        return ''
    return next((h.get('hash_string', '') for h in hashes if h.get('type_name') == full), '')


@functools.lru_cache(maxsize=256)
def message_definition(type_name):
    """Return the MessageDefinition of an installed type ('pkg/msg/Name' or 'pkg/Name')."""
    full = full_type_name(type_name)
    digest = type_hash(full)
    try:
        return MessageDefinition(full, 'ros2msg',
                                 _full_text(full, '.msg', 'MSG', msg_dependencies), digest)
    except FileNotFoundError:
        pass
    try:
        def idl_deps(text, _package):
            return sorted(set(_IDL_INCLUDE.findall(text)))
        text = _full_text(full, '.idl', 'IDL', idl_deps)
        return MessageDefinition(full, 'ros2idl', SEPARATOR + f'IDL: {full}\n' + text, digest)
    except FileNotFoundError:
        return MessageDefinition(full, '', '', digest)
