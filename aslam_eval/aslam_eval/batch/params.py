"""The parameters the demo gives each node, read the way the demo passes them.

For node N of package P the demo starts it with ``--params-file`` robot.yaml, then
aslam_bringup/config/N.yaml, then ``-p`` values of its own (aslam_bringup.demo.node_params and
processes.parameter_files); the node declares every field of its configs with the config's
default, which is what P/config/N.yaml lists. Here the same files are read in the same order
(later wins) with aslam_common.params.values_from_yaml and the configs are built with
from_values, so a default is never restated.
"""

import importlib
import pathlib

from aslam_common.params import from_values, specs, values_from_yaml

ROBOT_YAML = 'robot.yaml'


def _root():
    import aslam_bringup.demo as demo
    return demo.ROOT


def demo_config_dir():
    """Return the folder of the demo's per-node YAML files (aslam_bringup.demo.config_dir)."""
    from aslam_bringup.demo import config_dir
    return pathlib.Path(config_dir())


def package_yaml(package, node):
    """Return the package's generated config/<node>.yaml (its defaults), or None."""
    source = _root() / package / 'config' / f'{node}.yaml'
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        shared = pathlib.Path(get_package_share_directory(package)) / 'config' / f'{node}.yaml'
        return shared if shared.is_file() else None
    except (ImportError, LookupError, ValueError):
        return None


def node_values(package, node, classes, specific=None, config_dir=None):
    """Return {parameter: value} for node as the demo starts it (defaults not included)."""
    folder = pathlib.Path(config_dir) if config_dir else demo_config_dir()
    files = [package_yaml(package, node), folder / ROBOT_YAML, folder / f'{node}.yaml']
    values = {}
    for path in files:
        if path is not None and path.is_file():
            values.update(values_from_yaml(path, node, classes))
    known = {s.name for cls in classes for s in specs(cls)}
    values.update({k: v for k, v in (specific or {}).items() if k in known})
    return values


def node_configs(package, node, specific=None, config_dir=None):
    """Return {config class: validated config} of the node (ParameterError if bad).

    The classes are the node's, from ``<package>.config.NODES[node]`` (what it declares).
    """
    classes = importlib.import_module(f'{package}.config').NODES[node]
    values = node_values(package, node, classes, specific, config_dir)
    out = {}
    for cls in classes:
        names = {s.name for s in specs(cls)}
        out[cls] = from_values(cls, {k: v for k, v in values.items() if k in names})
    return out
