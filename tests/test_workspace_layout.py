"""The colcon-built tree has the layout ros2 run and ros2 launch expect on a real install."""

import ast
import configparser
import os
import xml.etree.ElementTree as ET

import pytest

from aslam_testing import INSTALL, ROOT

ALL_PACKAGES = sorted(p.parent.name for p in ROOT.glob('aslam_*/package.xml'))
PYTHON_PACKAGES = [p for p in ALL_PACKAGES if p != 'aslam_msgs']
# `ros2 run <package> <executable>` names users rely on (the explorer moved to aslam_explorer);
# the other packages are libraries with no executable.
EXECUTABLES = {
    'aslam_lidar_driver': {'ld_oem_driver'}, 'aslam_base_lora': {'base_driver'},
    'aslam_slam': {'slam', 'offline_slam'}, 'aslam_frontier': {'frontier'},
    'aslam_planner': {'planner'}, 'aslam_explorer': {'explorer'}, 'aslam_sim': {'sim'},
    'aslam_bringup': {'demo'},
    'aslam_tools': {'record', 'play', 'foxglove_bridge', 'report', 'map_saver', 'reindex'},
    'aslam_eval': {'explore_batch', 'make_world', 'oracle_tour', 'sweep'},
}


def console_scripts(package):
    """Return {executable: 'module:function'} parsed from the package's setup.py."""
    tree = ast.parse((ROOT / package / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    entries = [e.value for e in value.elts]
                    return dict(tuple(part.strip() for part in e.split('=')) for e in entries)
    return {}


@pytest.mark.parametrize('package', ALL_PACKAGES)
def test_package_xml_format3(package):
    root = ET.parse(ROOT / package / 'package.xml').getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == package
    for tag in ('version', 'description', 'maintainer', 'license'):
        assert root.findtext(tag), f'{package}/package.xml lacks <{tag}>'
    build_type = root.find('export/build_type').text
    assert build_type == ('ament_cmake' if package == 'aslam_msgs' else 'ament_python')


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_ament_python_layout(package):
    src = ROOT / package
    assert (src / 'resource' / package).is_file()
    assert (src / package / '__init__.py').is_file()
    cfg = configparser.ConfigParser()
    cfg.read(src / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{package}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{package}'


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_colcon_installed_executables_and_index(package):
    prefix = INSTALL / package
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
    assert marker.is_file(), f'missing ament index marker {marker}'
    assert (prefix / 'share' / package / 'package.xml').is_file()
    scripts = console_scripts(package)
    assert set(scripts) >= EXECUTABLES.get(package, set()), f'{package} lost an executable'
    for exe, target in scripts.items():
        path = prefix / 'lib' / package / exe
        assert path.is_file() and os.access(path, os.X_OK), f'{path} not installed'
        module = target.split(':')[0]
        module_file = ROOT / package / (module.replace('.', '/') + '.py')
        assert module_file.is_file(), f'{exe} points at missing module {module}'


def test_msgs_installed_in_index():
    prefix = INSTALL / 'aslam_msgs'
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' /
            'aslam_msgs').is_file()
    for rel in ('msg/Frontier.msg', 'msg/FrontierArray.msg', 'msg/ExplorationStatus.msg',
                'msg/BaseStatus.msg', 'srv/SaveMap.srv', 'srv/SelectGoal.srv',
                'srv/PlanPath.srv', 'action/Explore.action', 'action/FollowPath.action'):
        assert (prefix / 'share' / 'aslam_msgs' / rel).is_file(), rel
