"""Typed parameter configs: one dataclass field per parameter, with default, unit, range, help.

A config is a dataclass whose fields are made with :func:`param` (a parameter) or
:func:`nested` (another config whose fields are flattened into the same namespace, optionally
behind a name prefix). Everything else reads that one source:

- :func:`specs` lists the flattened parameters (name, type, default, unit, range, help);
- :func:`from_values` checks types and ranges field by field, builds the config and runs its
  ``validate()`` (cross-field rules), raising :class:`ParameterError` naming the parameter;
- :func:`yaml_text` and :func:`markdown_table` generate the package YAML and README tables;
- ``aslam_common.ros.params`` declares the specs as ROS parameters with descriptors.

No rclpy here: the same configs serve the nodes, the offline tools and the tests.
"""

from dataclasses import dataclass, field, fields
import math

TYPES = ('bool', 'int', 'float', 'str', 'floats', 'ints', 'strs')


class ParameterError(ValueError):
    """A parameter with a bad value; ``name`` is the parameter, the text says why."""

    def __init__(self, name, reason):
        super().__init__(f'parameter {name!r}: {reason}')
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class ParamSpec:
    """One flattened parameter of a config."""

    name: str                 # ROS parameter name
    path: tuple               # attribute path in the config object
    type: str                 # one of TYPES
    default: object
    description: str
    unit: str = ''
    low: float = None         # inclusive bounds (None = open)
    high: float = None
    gt: float = None          # exclusive lower bound (a period or a size: > 0)
    choices: tuple = ()
    runtime: bool = False     # the node applies a change while running
    length: int = None        # fixed array length

    def help(self):
        """Return the one-line description with unit, range and choices."""
        text = self.description
        extra = []
        if self.unit:
            extra.append(self.unit)
        if self.gt is not None:
            extra.append(f'> {_fmt(self.gt)}' + (
                f', <= {_fmt(self.high)}' if self.high is not None else ''))
        elif self.low is not None or self.high is not None:
            lo = '' if self.low is None else _fmt(self.low)
            hi = '' if self.high is None else _fmt(self.high)
            extra.append(f'range [{lo}, {hi}]' if lo and hi else
                         (f'>= {lo}' if lo else f'<= {hi}'))
        if self.choices:
            extra.append('one of ' + ', '.join(self.choices))
        return text + (f' ({"; ".join(extra)})' if extra else '')


def _fmt(value):
    return repr(value) if isinstance(value, str) else f'{value:g}' if isinstance(
        value, float) else str(value)


def _infer_type(default):
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'int'
    if isinstance(default, float):
        return 'float'
    if isinstance(default, str):
        return 'str'
    if isinstance(default, (tuple, list)) and default:
        first = default[0]
        if isinstance(first, str):
            return 'strs'
        if isinstance(first, int) and not isinstance(first, bool) and all(
                isinstance(v, int) for v in default):
            return 'ints'
        return 'floats'
    raise TypeError(f'cannot infer a parameter type from {default!r}: pass type=')


def param(default, description, *, unit='', low=None, high=None, gt=None, choices=(),
          runtime=False, type=None, length=None):
    """Return a dataclass field that is one parameter (arrays default to tuples).

    low/high are inclusive bounds, gt an exclusive lower bound (``gt=0`` for periods, sizes and
    rates that must be positive); arrays of numbers are bounded item by item.
    """
    kind = type or _infer_type(default)
    if kind not in TYPES:
        raise TypeError(f'unknown parameter type {kind!r}')
    if isinstance(default, list):
        default = tuple(default)
    meta = {'aslam_param': {'type': kind, 'description': description, 'unit': unit, 'low': low,
                            'high': high, 'gt': gt, 'choices': tuple(choices),
                            'runtime': runtime, 'length': length}}
    return field(default=default, metadata=meta)


def nested(cls, prefix=''):
    """Return a dataclass field holding a sub-config whose parameters are named prefix+name."""
    return field(default_factory=cls, metadata={'aslam_nested': prefix})


def specs(cls, prefix='', path=()):
    """Return the flattened ParamSpec list of a config class, in field order."""
    out = []
    for f in fields(cls):
        if 'aslam_nested' in f.metadata:
            out += specs(f.default_factory, prefix + f.metadata['aslam_nested'], path + (f.name,))
        elif 'aslam_param' in f.metadata:
            m = f.metadata['aslam_param']
            out.append(ParamSpec(name=prefix + f.name, path=path + (f.name,), default=f.default,
                                 **m))
    names = [s.name for s in out]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise TypeError(f'{cls.__name__}: parameter names used twice: {sorted(dup)}')
    return out


def spec_map(cls):
    """Return {name: ParamSpec} of a config class."""
    return {s.name: s for s in specs(cls)}


def check(spec, value):
    """Return value converted to the spec's type, or raise ParameterError naming it."""
    name, kind = spec.name, spec.type
    is_num = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == 'bool':
        ok = isinstance(value, bool)
    elif kind == 'int':
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind == 'float':
        ok = is_num
    elif kind == 'str':
        ok = isinstance(value, str)
    else:
        seq = isinstance(value, (list, tuple)) or type(value).__name__ == 'array'
        item = {'floats': lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
                'ints': lambda v: isinstance(v, int) and not isinstance(v, bool),
                'strs': lambda v: isinstance(v, str)}[kind]
        ok = seq and all(item(v) for v in value)
    if not ok:
        raise ParameterError(name, f'{value!r} is not a {kind} value')
    if kind == 'float':
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(name, f'must be finite, got {value}')
    elif kind == 'floats':
        value = tuple(float(v) for v in value)
        if not all(math.isfinite(v) for v in value):
            raise ParameterError(name, f'must be finite numbers, got {list(value)}')
    elif kind in ('ints', 'strs'):
        value = tuple(value)
    if spec.length is not None and len(value) != spec.length:
        raise ParameterError(name, f'needs {spec.length} values, got {len(value)}')
    items = value if kind in ('floats', 'ints') else (value,) if kind in ('int', 'float') else ()
    for v in items:
        if spec.gt is not None and not v > spec.gt:
            raise ParameterError(name, f'must be > {_fmt(spec.gt)}, got {_fmt(v)}')
        if spec.low is not None and v < spec.low:
            raise ParameterError(name, f'must be >= {_fmt(spec.low)}, got {_fmt(v)}')
        if spec.high is not None and v > spec.high:
            raise ParameterError(name, f'must be <= {_fmt(spec.high)}, got {_fmt(v)}')
    if spec.choices:
        for v in (value if kind == 'strs' else (value,)):
            if v not in spec.choices:
                raise ParameterError(name, f'{v!r} is not one of {", ".join(spec.choices)}')
    return value


def check_fields(obj):
    """Check every parameter field of a config object (not its nested ones) against its spec.

    For a config built in code (tests, offline tools), so it is held to the ranges a config
    built from parameters is; call it first in ``validate()``.
    """
    for f in fields(obj):
        if 'aslam_param' in f.metadata:
            spec = ParamSpec(name=f.name, path=(f.name,), default=f.default,
                             **f.metadata['aslam_param'])
            check(spec, getattr(obj, f.name))


def _build(cls, flat, path=()):
    kwargs = {}
    for f in fields(cls):
        if 'aslam_nested' in f.metadata:
            kwargs[f.name] = _build(f.default_factory, flat, path + (f.name,))
        elif path + (f.name,) in flat:
            kwargs[f.name] = flat[path + (f.name,)]
    return cls(**kwargs)


def _validate(obj):
    for f in fields(obj):
        if 'aslam_nested' in f.metadata:
            _validate(getattr(obj, f.name))
    validate = getattr(obj, 'validate', None)
    if validate is not None:
        validate()


def from_values(cls, values=None, *, unknown='error'):
    """Return a validated config built from {parameter name: value} (missing = default).

    Raises ParameterError naming the first bad parameter. ``unknown`` says what to do with
    names the config does not have: 'error' or 'ignore'.
    """
    table = spec_map(cls)
    values = dict(values or {})
    extra = sorted(set(values) - set(table))
    if extra and unknown == 'error':
        raise ParameterError(extra[0], f'not a parameter of {cls.__name__}')
    flat = {}
    for name, spec in table.items():
        flat[spec.path] = check(spec, values[name]) if name in values else spec.default
    obj = _build(cls, flat)
    try:
        _validate(obj)
    except ParameterError:
        raise
    except ValueError as exc:
        raise ParameterError(cls.__name__, str(exc)) from exc
    return obj


def to_values(obj):
    """Return {parameter name: value} of a config object."""
    out = {}
    for spec in specs(type(obj)):
        value = obj
        for part in spec.path:
            value = getattr(value, part)
        out[spec.name] = value
    return out


def replace(obj, changes):
    """Return a new validated config: obj with {parameter name: value} changes applied."""
    values = to_values(obj)
    values.update(changes)
    return from_values(type(obj), values)


def require(condition, name, reason):
    """Raise ParameterError(name, reason) unless condition holds (for validate() methods)."""
    if not condition:
        raise ParameterError(name, reason)


def _yaml_value(value):
    import yaml
    if isinstance(value, tuple):
        value = list(value)
    text = yaml.safe_dump(value, default_flow_style=True, width=1000).strip()
    if text.endswith('...'):
        text = text[:-3].strip()
    return text


def yaml_text(node_name, config_classes, header=''):
    """Return a ROS parameter YAML for node_name holding every default of the configs."""
    lines = [f'# {line}'.rstrip() for line in header.splitlines()] if header else []
    lines += [f'{node_name}:', '  ros__parameters:']
    for cls in config_classes:
        for spec in specs(cls):
            lines.append(f'    # {spec.help()}')
            lines.append(f'    {spec.name}: {_yaml_value(spec.default)}')
    return '\n'.join(lines) + '\n'


def markdown_table(config_classes):
    """Return a Markdown table of the configs' parameters: name, type, default, meaning."""
    rows = ['| parameter | type | default | runtime | meaning |', '|---|---|---|---|---|']
    for cls in config_classes:
        for spec in specs(cls):
            default = _yaml_value(spec.default).replace('|', '\\|')
            meaning = spec.help().replace('|', '\\|')
            rows.append(f'| `{spec.name}` | {spec.type} | `{default}` | '
                        f'{"yes" if spec.runtime else "no"} | {meaning} |')
    return '\n'.join(rows) + '\n'



def values_from_yaml(path, node_name, config_classes):
    """Return {name: value} for the configs from a ROS parameter YAML's node section.

    Reads ``node_name`` and ``/**`` sections (ros__parameters), as ``--params-file`` does, for
    the offline tools that take the node's YAML. Names no config has raise ParameterError.
    """
    import yaml
    try:
        with open(path, encoding='utf-8') as stream:
            doc = yaml.safe_load(stream) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(str(path), f'cannot read parameter file: {exc}') from None
    known = {s.name for cls in config_classes for s in specs(cls)}
    values = {}
    for key in ('/**', node_name, '/' + node_name):
        section = doc.get(key) if isinstance(doc, dict) else None
        if isinstance(section, dict):
            params = section.get('ros__parameters') or {}
            for name, value in params.items():
                if key != '/**' and name not in known and name != 'use_sim_time':
                    raise ParameterError(name, f'{path}: not a parameter of {node_name}')
                if name in known:
                    values[name] = value
    return values


__all__ = ['ParamSpec', 'ParameterError', 'check', 'check_fields', 'from_values',
           'markdown_table', 'nested', 'param', 'replace', 'require', 'spec_map', 'specs',
           'to_values', 'values_from_yaml', 'yaml_text']
