"""Helpers for tests that run installed aslam nodes as real processes over DDS on loopback."""

import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest


def _workspace_root():
    """Return the source checkout: the first folder up from here or cwd with aslam_msgs/."""
    for start in (pathlib.Path(__file__).resolve(), pathlib.Path.cwd().resolve()):
        for folder in start.parents if start.is_file() else (start, *start.parents):
            if (folder / 'aslam_msgs' / 'package.xml').is_file():
                return folder
    return pathlib.Path.cwd()


ROOT = _workspace_root()
SHARED = pathlib.Path(os.environ.get('ASLAM_SHARED', ROOT.parent / 'shared'))
INSTALL = ROOT / 'install'


def package_prefix(package):
    """Return the install prefix of a package from AMENT_PREFIX_PATH, as ros2 pkg prefix does."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        marker = pathlib.Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
        if prefix and (marker / package).exists():
            return pathlib.Path(prefix)
    pytest.fail(f'package {package} not found on AMENT_PREFIX_PATH: run `make setup` and '
                'source scripts/activate.sh')


def executable(package, name):
    """Return the installed path of a console script, as `ros2 run package name` would."""
    path = package_prefix(package) / 'lib' / package / name
    if not path.exists():
        pytest.fail(f'{path} not installed: run `make setup` (colcon build) first')
    return path


def _param_args(params):
    args = []
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(repr(v) if isinstance(v, str) else str(v) for v in value) + ']'
        else:
            text = str(value)
        args += ['-p', f'{key}:={text}']
    return args


class NodeProcess:
    """One node started like `ros2 run pkg exe --ros-args -p k:=v`, output kept in a file."""

    def __init__(self, package, name, params=None, args=(), log_dir=None, env=None):
        self.name = name
        log_dir = pathlib.Path(log_dir or '.')
        self.log_path = log_dir / f'{name}.log'
        cmd = [sys.executable, str(executable(package, name)), *args]
        if params:
            cmd += ['--ros-args', *_param_args(params)]
        self.cmd = cmd
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env or os.environ.copy(), start_new_session=True)

    def output(self):
        """Return everything the process printed so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def alive(self):
        return self.proc.poll() is None

    def stop(self, timeout=10.0):
        """SIGINT, then SIGKILL after timeout; return the exit code."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        self._log.close()
        return self.proc.returncode


def wait_for(predicate, timeout, period=0.05, spin=None):
    """Poll predicate until it returns truthy or timeout seconds pass; return its last value."""
    deadline = time.monotonic() + timeout
    value = predicate()
    while not value and time.monotonic() < deadline:
        if spin is not None:
            spin(period)
        else:
            time.sleep(period)
        value = predicate()
    return value


def action_answers(client, timeout, spin=None, resend_s=2.0):
    """Wait until an action server's answers reach this ActionClient; call after server_is_ready.

    server_is_ready() sees the request paths only. Until the server has discovered the client's
    reply readers its answers are dropped (rmw: "failed to send response"), and a lost answer to
    a goal leaves the goal running with the client never told. A result request for an unknown
    goal id is answered at once (STATUS_UNKNOWN) and changes nothing on the server, so one is
    sent, again every resend_s, until answered. The client's reply readers are created, and
    announced, in the order goal, cancel, result: once the result reply arrives the goal reply
    path is matched too. Returns whether an answer came within timeout.
    """
    import uuid

    from rclpy.action.client import ClientGoalHandle
    from unique_identifier_msgs.msg import UUID
    probe = ClientGoalHandle(client, UUID(uuid=list(uuid.uuid4().bytes)), None)
    return _resend(lambda: client._get_result_async(probe), timeout, spin, resend_s) is not None


def first_answer(client, request, timeout, spin, resend_s=2.0):
    """Call a service, sending the request again every resend_s until it is answered.

    For the first call to a new server only, and only with a request that is safe to repeat:
    service_is_ready() sees the request path, but until the server has discovered the
    client's reply reader its answers are dropped (rmw: "failed to send response"). Returns
    the response, or None if none came within timeout.
    """
    future = _resend(lambda: client.call_async(request), timeout, spin, resend_s)
    return None if future is None else future.result()


def _resend(send, timeout, spin, resend_s):
    """Call send() (it returns a Future) again every resend_s until one is done; that Future.

    None if none was done within timeout.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        future = send()
        if wait_for(future.done, min(resend_s, max(deadline - time.monotonic(), 0.0)),
                    spin=spin):
            return future
    return None
