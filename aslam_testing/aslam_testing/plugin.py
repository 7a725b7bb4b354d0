"""pytest plugin of aslam (``-p aslam_testing.plugin``): DDS isolation, nodes as processes.

Loaded by the workspace's pytest configuration, so every package's test/ folder gets the same
fixtures: ``ros_domain``, ``rclpy_context``, ``launch``, ``shared_dir``.

Why the imports at load (:data:`INSTALLED`): the workspace keeps each package's sources as
``<pkg>/<pkg>/`` beside ``<pkg>/test/``, and pytest's importlib mode names a test module after
its path (``<pkg>.test.test_x``), registering the *folder* ``<pkg>/`` as the package ``<pkg>``
unless the real one is imported first. The installed aslam packages are found on
AMENT_PREFIX_PATH (nothing to keep in step by hand) and imported when this plugin loads,
before any test folder's conftest.
"""

import importlib
import itertools
import os
import pathlib
import sys

import pytest

from aslam_testing import SHARED, NodeProcess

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


def installed_python_packages():
    """Return the names of installed aslam_* packages that are importable Python packages."""
    names = set()
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        index = pathlib.Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
        if prefix and index.is_dir():
            names.update(p.name for p in index.iterdir() if p.name.startswith('aslam_'))
    found = []
    for name in sorted(names):
        try:
            importlib.import_module(name)
        except ImportError:     # an interface-only package (aslam_msgs) has no top module
            continue
        found.append(name)
    return found


# At plugin load, before pytest reads any package's test/conftest.py.
INSTALLED = installed_python_packages()
