"""Declare typed configs as ROS parameters; apply or refuse every change made at runtime.

``NodeParameters(node, SomeConfig, OtherConfig, on_change=...)`` declares every field of the
configs (aslam_common.params) with a ParameterDescriptor carrying its type, description, unit,
range and ``read_only`` (true unless the field is marked ``runtime``), reads the values, and
builds the configs once (ParameterError names the bad one). A ``ros2 param set`` then either:

- is refused by rclpy (read-only parameter), or by the config's own checks with the reason;
- or builds the new config and hands it to ``on_change(configs, names)``, which applies it or
  raises ValueError with a reason, which goes back to the caller as the refusal.

``use_sim_time`` can only be set at start-up: a node's stamps come from the clock it started
with (a driver mapping device time onto ROS time would freeze on a switch), so a runtime change
is refused with that reason.
"""

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.parameter import Parameter

from aslam_common.params import (
    ParameterError,
    from_values,
    replace,
    specs,
    values_from_yaml,
)

_ROS_TYPES = {
    'bool': ParameterType.PARAMETER_BOOL, 'int': ParameterType.PARAMETER_INTEGER,
    'float': ParameterType.PARAMETER_DOUBLE, 'str': ParameterType.PARAMETER_STRING,
    'floats': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'ints': ParameterType.PARAMETER_INTEGER_ARRAY,
    'strs': ParameterType.PARAMETER_STRING_ARRAY,
}
_EMPTY = {'floats': Parameter.Type.DOUBLE_ARRAY, 'ints': Parameter.Type.INTEGER_ARRAY,
          'strs': Parameter.Type.STRING_ARRAY}
STARTUP_ONLY = ('use_sim_time',)


def descriptor(spec):
    """Return the ParameterDescriptor of a ParamSpec."""
    d = ParameterDescriptor(name=spec.name, description=spec.help(),
                            read_only=not spec.runtime)
    if spec.type == 'float':
        # Integers are accepted for doubles (`-p speed:=2`), so the type stays dynamic; the
        # config's own check converts and bounds it.
        d.dynamic_typing = True
        if spec.low is not None and spec.high is not None:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    else:
        d.type = _ROS_TYPES[spec.type]
        if spec.type == 'int' and spec.low is not None and spec.high is not None:
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                            step=0)]
    constraints = []
    if spec.gt is not None:
        constraints.append(f'> {spec.gt:g}')
    if spec.choices:
        constraints.append('one of: ' + ', '.join(spec.choices))
    d.additional_constraints = '; '.join(constraints)
    return d


def _plain(value):
    if value is None:
        return None
    if type(value).__name__ == 'array' or isinstance(value, list):
        return tuple(value)
    return value


class NodeParameters:
    """The declared parameters of one node, as validated config objects."""

    def __init__(self, node, *config_classes, on_change=None):
        self._node = node
        self._classes = config_classes
        self._on_change = on_change
        self._owner = {}
        self.configs = {}
        for cls in config_classes:
            values = {}
            for spec in specs(cls):
                if spec.name in self._owner:
                    raise TypeError(f'parameter {spec.name!r} declared by two configs')
                self._owner[spec.name] = cls
                default = spec.default
                if isinstance(default, tuple):
                    default = list(default) if default else _EMPTY[spec.type]
                value = node.declare_parameter(spec.name, default, descriptor(spec)).value
                value = _plain(value)
                values[spec.name] = spec.default if value is None else value
            self.configs[cls] = from_values(cls, values)
        self._use_sim_time = node.get_parameter('use_sim_time').value
        node.add_on_set_parameters_callback(self._on_set)

    def __getitem__(self, cls):
        return self.configs[cls]

    def _on_set(self, parameters):
        changes = {}
        for p in parameters:
            if p.name in STARTUP_ONLY:
                if p.value != self._use_sim_time:
                    return SetParametersResult(
                        successful=False,
                        reason=f'{p.name} can only be set at start-up '
                               f'(--ros-args -p {p.name}:=...): the node keeps the clock it '
                               'started with')
                continue
            cls = self._owner.get(p.name)
            if cls is None:
                continue
            changes.setdefault(cls, {})[p.name] = _plain(p.value)
        if not changes:
            return SetParametersResult(successful=True)
        new = dict(self.configs)
        try:
            for cls, values in changes.items():
                new[cls] = replace(self.configs[cls], values)
            if self._on_change is not None:
                self._on_change(new, sorted(n for v in changes.values() for n in v))
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.configs = new
        self._node.get_logger().info(
            'parameters changed: ' + ', '.join(
                f'{n}={v!r}' for vals in changes.values() for n, v in vals.items()))
        return SetParametersResult(successful=True)


__all__ = ['NodeParameters', 'STARTUP_ONLY', 'descriptor', 'values_from_yaml']
