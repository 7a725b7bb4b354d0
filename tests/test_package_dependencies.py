"""Every ROS package and rosdep-keyed library a package imports is declared in its package.xml.

On a real Jazzy install rosdep and colcon only know what package.xml says; an import that is
missing there works here (everything sits in one venv) and breaks on the robot.
"""

import ast
import pathlib
import sys
import xml.etree.ElementTree as ET

import pytest

from aslam_testing import ROOT

PYTHON_PACKAGES = sorted(p.parent.name for p in ROOT.glob('aslam_*/package.xml')
                         if '<build_type>ament_python</build_type>' in p.read_text())

# import name -> rosdep key, for the libraries that have one (pip-only ones such as kiss_icp,
# rosbags, mcap, foxglove and tcod come from requirements.txt; see README).
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'sklearn': 'python3-sklearn',
               'yaml': 'python3-yaml', 'PIL': 'python3-pil', 'serial': 'python3-serial',
               'matplotlib': 'python3-matplotlib', 'skimage': 'python3-skimage',
               'numba': 'python3-numba'}


def ros_package_names():
    """Names of every ROS package visible in this environment (ament index markers)."""
    names = set(PYTHON_PACKAGES) | {'aslam_msgs', 'rclpy', 'tf2_msgs'}
    for prefix in [pathlib.Path(sys.prefix)] + list((ROOT / 'install').glob('*')):
        index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
        if index.is_dir():
            names.update(p.name for p in index.iterdir())
    return names


def imported_top_level_names(package):
    names = set()
    for path in (ROOT / package / package).rglob('*.py'):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split('.')[0])
    return names


def declared_dependencies(package):
    root = ET.parse(ROOT / package / 'package.xml').getroot()
    tags = ('depend', 'exec_depend', 'build_export_depend')
    return {element.text.strip() for tag in tags for element in root.iter(tag)}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_imports_are_declared(package):
    ros_packages = ros_package_names()
    declared = declared_dependencies(package)
    missing = []
    for name in sorted(imported_top_level_names(package) - {package}):
        key = name if name in ros_packages else ROSDEP_KEYS.get(name)
        if key and key not in declared:
            missing.append(key)
    assert not missing, f'{package}/package.xml lacks exec_depend on {missing}'
