"""Shared pytest fixtures: DDS isolation and running installed nodes as real processes.

Helpers for test modules live in tests/aslam_testing.py (``from aslam_testing import wait_for``);
this file puts tests/ on sys.path so every package's test/ folder can import it.
"""

import itertools
import os
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT / 'tests'))

# pytest's importlib mode would otherwise register the source folder /work/main/<pkg> (which
# holds the package folder <pkg>/<pkg>) as the package itself; importing the installed
# packages first makes `import aslam_sim.world` in <pkg>/test/ resolve to the real package.
import aslam_base_lora  # noqa: E402, F401, I001
import aslam_bringup  # noqa: E402, F401
import aslam_frontier  # noqa: E402, F401
import aslam_lidar_driver  # noqa: E402, F401
import aslam_planner  # noqa: E402, F401
import aslam_sim  # noqa: E402, F401
import aslam_slam  # noqa: E402, F401
from aslam_testing import SHARED, NodeProcess  # noqa: E402
import aslam_tools  # noqa: E402, F401

# Every pytest process gets its own block of DDS domains so parallel runs never cross-talk;
# each test that needs ROS takes the next id of the block (domains 100..229 are unused by CI
# defaults, 0 is the ROS default and deliberately avoided).
_BASE_DOMAIN = 100 + (os.getpid() % 13) * 10
_domains = itertools.count()
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(_BASE_DOMAIN))
os.environ.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')


def _next_domain():
    return _BASE_DOMAIN + (next(_domains) % 10)


@pytest.fixture
def shared_dir():
    """Path of the read-only ../shared folder (real data and maps)."""
    if not SHARED.is_dir():
        pytest.fail(f'missing {SHARED}: tests need the shared/ folder beside the repo')
    return SHARED


@pytest.fixture
def ros_domain(monkeypatch):
    """Give the test a DDS domain of its own, set in os.environ for it and its children."""
    domain = _next_domain()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return domain


@pytest.fixture
def rclpy_context(ros_domain):
    """Initialise a private rclpy context on the test's domain; shut it down afterwards."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    yield ctx
    ctx.try_shutdown()


@pytest.fixture
def launch(tmp_path, ros_domain):
    """Start installed nodes as subprocesses on the test's domain; all stopped at teardown.

    Usage: ``node = launch('aslam_sim', 'sim', {'world': 'paper_corridor'})``.
    On failure the node logs are printed, so a red test shows what each node said.
    """
    started = []

    def _launch(package, name, params=None, args=()):
        node = NodeProcess(package, name, params, args, log_dir=tmp_path)
        started.append(node)
        return node

    yield _launch
    for node in reversed(started):
        node.stop()
    for node in started:
        text = node.output()
        if text.strip():
            sys.stdout.write(f'\n----- {node.name} ({" ".join(node.cmd[1:])}) -----\n')
            sys.stdout.write(text[-6000:])
