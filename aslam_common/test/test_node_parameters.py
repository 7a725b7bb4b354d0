"""NodeParameters over real DDS: a set through the SetParameters service is applied or refused."""

from dataclasses import dataclass
import threading

import pytest
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from aslam_common.params import ParameterError, param, require
from aslam_common.ros.params import NodeParameters


@dataclass(frozen=True)
class Demo:
    strategy: str = param('paper', 'strategy', choices=('paper', 'nearest'), runtime=True)
    speed: float = param(1.0, 'speed factor', low=0.1, high=10.0, runtime=True)
    frame: str = param('map', 'frame (start-up only)')
    limit: int = param(5, 'limit', low=1, runtime=True)

    def validate(self):
        require(self.strategy != 'nearest' or self.limit > 1, 'limit', 'nearest needs > 1')


@pytest.fixture
def served(rclpy_context):
    applied = []

    def on_change(configs, names):
        cfg = configs[Demo]
        if cfg.limit == 13:
            raise ValueError('limit 13 is refused by the node')
        applied.append((names, cfg))

    node = rclpy.create_node('demo', context=rclpy_context)
    params = NodeParameters(node, Demo, on_change=on_change)
    client_node = rclpy.create_node('client', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(client_node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    client = client_node.create_client(SetParameters, '/demo/set_parameters')
    assert client.wait_for_service(timeout_sec=10.0)

    def set_params(**values):
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        future = client.call_async(request)
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        assert done.wait(10.0), 'no answer from /demo/set_parameters'
        return future.result().results

    yield params, applied, set_params
    executor.shutdown()
    node.destroy_node()
    client_node.destroy_node()


def test_runtime_parameter_is_applied(served):
    params, applied, set_params = served
    (result,) = set_params(strategy='nearest')
    assert result.successful
    assert params[Demo].strategy == 'nearest'
    assert applied and applied[-1][0] == ['strategy']


@pytest.mark.parametrize(('values', 'reason'), [
    ({'frame': 'odom'}, 'read-only'),
    ({'strategy': 'bogus'}, "'bogus' is not one of paper, nearest"),
    ({'speed': -1.0}, 'speed'),
    ({'limit': 13}, 'limit 13 is refused by the node'),
    ({'use_sim_time': True}, 'only be set at start-up'),
])
def test_refused_changes_say_why_and_change_nothing(served, values, reason):
    params, applied, set_params = served
    before = params[Demo]
    (result,) = set_params(**values)
    assert not result.successful
    assert reason in result.reason
    assert params[Demo] == before and not applied


def test_cross_field_rule_is_checked_at_runtime(served):
    params, _, set_params = served
    assert set_params(limit=1)[0].successful
    (result,) = set_params(strategy='nearest')
    assert not result.successful and 'nearest needs > 1' in result.reason
    assert params[Demo].strategy == 'paper'


def test_bad_startup_value_raises_parameter_error(rclpy_context):
    node = rclpy.create_node('bad', context=rclpy_context,
                             parameter_overrides=[Parameter('strategy', value='bogus')])
    with pytest.raises(ParameterError, match='strategy'):
        NodeParameters(node, Demo)
    node.destroy_node()
