"""Set a running node's parameters over DDS, as `ros2 param set` does (SetParameters service)."""

from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from aslam_testing import first_answer


class ParameterClient:
    """Calls /<node>/set_parameters from a test node; spin(period) spins that node's executor."""

    def __init__(self, node, target, spin):
        self._node = node
        self._client = node.create_client(SetParameters, f'/{target.lstrip("/")}/set_parameters')
        self._spin = spin
        self.target = target

    def close(self):
        """Destroy the service client (the test node lives on)."""
        self._node.destroy_client(self._client)

    def set(self, timeout=20.0, **values):
        """Set values ({name: value}) in one request; return the SetParametersResult list."""
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        response = first_answer(self._client, request, timeout, self._spin)
        assert response is not None, f'no answer from /{self.target}/set_parameters'
        return response.results

    def set_one(self, name, value, timeout=20.0):
        """Set one parameter; return its SetParametersResult (successful, reason)."""
        (result,) = self.set(timeout, **{name: value})
        return result


def set_parameters(node, target, spin, timeout=20.0, **values):
    """Set values on node `target` from the test node `node` in one request; return results."""
    client = ParameterClient(node, target, spin)
    try:
        return client.set(timeout, **values)
    finally:
        client.close()
