"""Every parameter YAML in aslam_bringup/config names a real node and only declared parameters.

Each node is started with robot.yaml and then its own YAML (as the demo and the launch files
do) and asked over DDS for its declared parameters; a key the node does not declare would be
silently ignored. robot.yaml (a ``/**`` section for every node) holds only keys some stack
node declares.
"""

import os
import pathlib

import pytest
from rcl_interfaces.srv import ListParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
import yaml

from aslam_bringup.processes import ROBOT_YAML, parameter_files
from aslam_testing import NodeProcess, first_answer, wait_for

CONFIG = pathlib.Path(__file__).resolve().parent.parent / 'config'
EXECUTABLES = {   # config stem: (package, executable, extra parameters needed to start)
    'sim': ('aslam_sim', 'sim', {}),
    'ld_oem_driver': ('aslam_lidar_driver', 'ld_oem_driver', {'host': '127.0.0.1', 'port': 9}),
    'base_driver': ('aslam_base_lora', 'base_driver', {}),
    'slam': ('aslam_slam', 'slam', {}),
    'frontier': ('aslam_frontier', 'frontier', {}),
    'planner': ('aslam_planner', 'planner', {}),
    'explorer': ('aslam_explorer', 'explorer', {}),
}


def _configs():
    return sorted(p for p in CONFIG.glob('*.yaml') if p.name != ROBOT_YAML)


def _robot_keys():
    doc = yaml.safe_load((CONFIG / ROBOT_YAML).read_text())
    assert list(doc) == ['/**'], f'{ROBOT_YAML}: one /** section for every node'
    return set(doc['/**']['ros__parameters'])


def test_every_config_belongs_to_a_stack_node():
    names = [p.stem for p in _configs()]
    assert {'sim', 'ld_oem_driver', 'frontier', 'planner', 'explorer'} <= set(names)
    for path in _configs():
        assert path.stem in EXECUTABLES, f'{path.name}: no such node in the stack'
        doc = yaml.safe_load(path.read_text())
        assert list(doc) == [path.stem], f'{path.name}: top key must be the node name'
        assert set(doc[path.stem]) == {'ros__parameters'}


@pytest.mark.timeout(120)
def test_config_keys_are_parameters_the_nodes_declare(tmp_path, rclpy_context):
    key = tmp_path / 'lora.key'
    key.write_bytes(os.urandom(32))
    key.chmod(0o600)
    nodes = {}
    for path in _configs():
        package, exe, extra = EXECUTABLES[path.stem]
        extra = dict(extra)
        if path.stem == 'base_driver':
            extra.update(key_file=str(key), port='socket://127.0.0.1:9')
        files = [a for f in parameter_files(path) for a in ('--params-file', str(f))]
        assert files[1] == str(CONFIG / ROBOT_YAML), 'robot.yaml comes first'
        nodes[path.stem] = NodeProcess(package, exe, extra, log_dir=tmp_path,
                                       args=['--ros-args', *files])
    robot_keys, robot_declared = _robot_keys(), set()
    probe = Node('config_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    try:
        for name, proc in nodes.items():
            doc = yaml.safe_load((CONFIG / f'{name}.yaml').read_text())
            keys = set(doc[name]['ros__parameters'])
            client = probe.create_client(ListParameters, f'/{name}/list_parameters')
            ready = wait_for(client.service_is_ready, 40,
                             spin=lambda t: executor.spin_once(timeout_sec=t))
            assert ready, f'{name} never came up:\n{proc.output()[-3000:]}'
            answer = first_answer(client, ListParameters.Request(), 20,
                                  spin=lambda t: executor.spin_once(timeout_sec=t))
            assert answer is not None, f'{name} did not answer list_parameters'
            declared = set(answer.result.names)
            assert keys <= declared, f'{name}.yaml: not declared by the node: {keys - declared}'
            robot_declared |= robot_keys & declared
        assert robot_keys == robot_declared, f'{ROBOT_YAML}: no node declares ' \
            f'{robot_keys - robot_declared}'
    finally:
        executor.shutdown()
        probe.destroy_node()
        for proc in nodes.values():
            proc.stop()
