"""Launch files, parameter YAMLs, Foxglove layout and docker files name only things that exist.

No launch, ros2cli or Docker engine runs here, so the files are checked statically: launch
files parse (ast), they are loaded against a recording stand-in of launch to call what they do
(key creation, shutdown on a node's exit), and every Node() names a console script of its
package (from setup.py) with parameters the node declares (from its PARAMETERS table /
declare_parameter calls); each config YAML belongs to the node of that name and sets only
declared parameters; compose.yaml parses,
its services share one ROS_DOMAIN_ID and their commands name existing launch files and
executables; the Dockerfile builds on ros:jazzy and pip-installs only pinned requirements.
"""

import ast
import importlib
import importlib.util
import json
import pathlib
import re
import shlex
import sys
import types

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
BRINGUP = ROOT / 'aslam_bringup'
LAUNCH_FILES = ('robot.launch.py', 'offboard.launch.py', 'sim.launch.py')
CONFIGS = {'sim.yaml': 'sim', 'ld_oem_driver.yaml': 'ld_oem_driver',
           'base_driver.yaml': 'base_driver', 'slam.yaml': 'slam', 'frontier.yaml': 'frontier',
           'planner.yaml': 'planner', 'explorer.yaml': 'explorer'}
EXECUTABLE_OF_NODE = {'sim': ('aslam_sim', 'sim'),
                      'ld_oem_driver': ('aslam_lidar_driver', 'ld_oem_driver'),
                      'base_driver': ('aslam_base_lora', 'base_driver'),
                      'slam': ('aslam_slam', 'slam'), 'frontier': ('aslam_frontier', 'frontier'),
                      'planner': ('aslam_planner', 'planner'),
                      'explorer': ('aslam_explorer', 'explorer')}
ALWAYS_DECLARED = {'use_sim_time'}
ROBOT_YAML = 'robot.yaml'    # a /** section every node reads before its own YAML


def console_scripts(package):
    """Return {executable: 'module:function'} from a package's setup.py (ast, not executed)."""
    tree = ast.parse((ROOT / package / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            entries = ast.literal_eval(node.value)['console_scripts']
            return dict(re.match(r'\s*(\S+)\s*=\s*(\S+)', e).groups() for e in entries)
    return {}


def _names_in_table(value):
    """Parameter names in a table literal: dict keys or first items of tuples."""
    if isinstance(value, ast.Dict):
        return {k.value for k in value.keys if isinstance(k, ast.Constant)}
    names = set()
    if isinstance(value, (ast.Tuple, ast.List)):
        for item in value.elts:
            if isinstance(item, (ast.Tuple, ast.List)) and item.elts and \
                    isinstance(item.elts[0], ast.Constant) and isinstance(item.elts[0].value, str):
                names.add(item.elts[0].value)
    elif isinstance(value, ast.BinOp):
        names |= _names_in_table(value.left) | _names_in_table(value.right)
    return names


def _runtime_table(obj):
    if callable(obj):
        obj = obj()
    if isinstance(obj, dict):
        return set(obj)
    return {row[0] for row in obj}


def declared_parameters(package, executable, node_name=None):
    """Names a node declares: its config classes (``<pkg>.config.NODES``), else its tables.

    Tables defined in the node module are read from its source; tables it imports from its own
    package (core modules, which import no message types) are imported and read.
    """
    try:
        nodes = importlib.import_module(f'{package}.config').NODES
    except (ImportError, AttributeError):
        nodes = {}
    if (node_name or executable) in nodes:
        from aslam_common.params import specs
        return set(ALWAYS_DECLARED) | {
            s.name for cls in nodes[node_name or executable] for s in specs(cls)}
    module_name = console_scripts(package)[executable].split(':')[0]
    path = ROOT / package / (module_name.replace('.', '/') + '.py')
    tree = ast.parse(path.read_text())
    names = set(ALWAYS_DECLARED)
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'attr', '') == 'declare_parameter' \
                and node.args and isinstance(node.args[0], ast.Constant):
            names.add(node.args[0].value)
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and 'PARAM' in t.id for t in node.targets):
            names |= _names_in_table(node.value)
        if isinstance(node, ast.ImportFrom) and node.module:
            source = node.module if node.level == 0 else \
                '.'.join(module_name.split('.')[:-node.level] + [node.module])
            for alias in node.names:
                if 'PARAM' in alias.name or alias.name == 'parameter_table':
                    names |= _runtime_table(getattr(importlib.import_module(source), alias.name))
    return names


def launch_nodes(filename):
    """Yield (package, executable, name, parameter dict keys) of each Node() in a launch file."""
    tree = ast.parse((BRINGUP / 'launch' / filename).read_text())
    dicts = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Dict) and \
                isinstance(node.targets[0], ast.Name):
            dicts[node.targets[0].id] = node.value
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'Node':
            kw = {k.arg: k.value for k in node.keywords}
            keys = set()
            for item in getattr(kw.get('parameters'), 'elts', []):
                item = dicts.get(item.id, item) if isinstance(item, ast.Name) else item
                if isinstance(item, ast.Dict):
                    keys |= {k.value for k in item.keys}
            yield (kw['package'].value, kw['executable'].value,
                   kw['name'].value if 'name' in kw else kw['executable'].value, keys)


@pytest.mark.parametrize('filename', LAUNCH_FILES)
def test_launch_file_parses_and_names_real_executables_and_parameters(filename):
    source = (BRINGUP / 'launch' / filename).read_text()
    tree = ast.parse(source)
    assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description'
               for n in tree.body)
    nodes = list(launch_nodes(filename))
    assert nodes
    for package, executable, name, keys in nodes:
        assert executable in console_scripts(package), f'{package} has no {executable}'
        if (package, executable) in EXECUTABLE_OF_NODE.values():
            assert name == executable, f'{filename}: node {name} would not read its YAML'
        undeclared = keys - declared_parameters(package, executable)
        assert not undeclared, f'{filename}: {executable} does not declare {undeclared}'
    for config in re.findall(r"'([a-z_]+\.yaml)'", source):
        assert config in CONFIGS or config == ROBOT_YAML, \
            f'{filename} uses unknown parameter file {config}'


def _first_parameter_sources(filename):
    """Yield (executable, LaunchConfiguration name) of each stack Node()'s first parameters."""
    tree = ast.parse((BRINGUP / 'launch' / filename).read_text())
    bound = {n.targets[0].id: n.value for n in ast.walk(tree)
             if isinstance(n, ast.Assign) and isinstance(n.targets[0], ast.Name)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'Node':
            kw = {k.arg: k.value for k in node.keywords}
            if (kw['package'].value, kw['executable'].value) not in EXECUTABLE_OF_NODE.values():
                continue
            first = kw['parameters'].elts[0]
            first = bound.get(first.id, first) if isinstance(first, ast.Name) else first
            name = first.args[0].value if isinstance(first, ast.Call) and first.args and \
                getattr(first.func, 'id', '') == 'LaunchConfiguration' else None
            yield kw['executable'].value, name


@pytest.mark.parametrize('filename', LAUNCH_FILES)
def test_every_stack_node_reads_the_robot_yaml_first(filename):
    source = (BRINGUP / 'launch' / filename).read_text()
    assert re.search(r"DeclareLaunchArgument\('robot_params_file', default_value=\w+\("
                     r"(?:'config', )?'robot\.yaml'\)", source), filename
    for executable, name in _first_parameter_sources(filename):
        assert name == 'robot_params_file', f'{filename}: {executable} reads {name} first'
    robot = yaml.safe_load((BRINGUP / 'config' / ROBOT_YAML).read_text())
    assert list(robot) == ['/**']
    declared = set().union(*(declared_parameters(*v) for v in EXECUTABLE_OF_NODE.values()))
    unused = set(robot['/**']['ros__parameters']) - declared
    assert not unused, f'{ROBOT_YAML}: no stack node declares {unused}'


def test_launch_files_cover_the_robot_offboard_split():
    executables = {f: {n[1] for n in launch_nodes(f)} for f in LAUNCH_FILES}
    assert executables['robot.launch.py'] == {'ld_oem_driver', 'base_driver'}
    assert {'slam', 'frontier', 'planner', 'explorer', 'foxglove_bridge'} <= \
        executables['offboard.launch.py']
    sim = (BRINGUP / 'launch' / 'sim.launch.py').read_text()
    assert 'sim' in executables['sim.launch.py']
    assert "'robot.launch.py'" in sim and "'offboard.launch.py'" in sim


@pytest.mark.parametrize('config, node', sorted(CONFIGS.items()))
def test_config_yaml_sets_only_declared_parameters(config, node):
    path = BRINGUP / 'config' / config
    if not path.is_file():
        pytest.skip(f'{config} not written yet (aslam_bringup demo work)')
    data = yaml.safe_load(path.read_text())
    assert list(data) == [node], f'{config} must configure node {node}'
    params = data[node]['ros__parameters']
    undeclared = set(params) - declared_parameters(*EXECUTABLE_OF_NODE[node])
    assert not undeclared, f'{config}: {node} does not declare {undeclared}'


def test_foxglove_layout_shows_the_stack_topics():
    layout = json.loads((BRINGUP / 'config' / 'foxglove_layout.json').read_text())
    panels = layout['configById']
    three_d = next(v for k, v in panels.items() if k.startswith('3D!'))
    assert {'/map', '/scan', '/plan', '/frontiers/markers'} <= set(three_d['topics'])
    plots = [v for k, v in panels.items() if k.startswith('Plot!')]
    assert any(p['value'] == '/exploration/status.coverage_pct' for v in plots
               for p in v['paths'])
    raw = {v['topicPath'] for k, v in panels.items() if k.startswith('RawMessages!')}
    assert raw == {'/exploration/status', '/base/status'}
    referenced = set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9_]+)"', json.dumps(layout['layout'])))
    assert referenced == set(panels)


def _commands(service):
    command = service['command']
    return shlex.split(command if isinstance(command, str) else ' '.join(command))


def test_compose_services_share_a_domain_and_run_existing_things():
    compose = yaml.safe_load((ROOT / 'docker' / 'compose.yaml').read_text())
    services = compose['services']
    assert {'robot', 'offboard', 'foxglove_bridge'} <= set(services)
    domains = {s['environment']['ROS_DOMAIN_ID'] for s in services.values()}
    assert len(domains) == 1
    for name, service in services.items():
        assert service['network_mode'] == 'host', name
        argv = _commands(service)
        assert argv[0] == 'ros2' and argv[1] in ('launch', 'run'), name
        if argv[1] == 'launch':
            assert argv[2] == 'aslam_bringup' and argv[3] in LAUNCH_FILES, name
            declared = set(re.findall(r"DeclareLaunchArgument\(\s*'(\w+)'",
                                      (BRINGUP / 'launch' / argv[3]).read_text()))
            used = {a.split(':=')[0] for a in argv[4:] if ':=' in a}
            assert used <= declared, f'{name}: unknown launch arguments {used - declared}'
        else:
            assert argv[3] in console_scripts(argv[2]), name
            params = {argv[i + 1].split(':=')[0] for i, a in enumerate(argv) if a == '-p'}
            assert params <= declared_parameters(argv[2], argv[3]), name


def test_dockerfile_builds_the_workspace_on_ros_jazzy():
    text = (ROOT / 'docker' / 'Dockerfile').read_text()
    assert re.search(r'^FROM ros:jazzy', text, re.MULTILINE)
    assert 'colcon build' in text and 'rm -rf /var/lib/apt/lists' in text
    packages = sorted(p.parent.name for p in ROOT.glob('aslam_*/package.xml'))
    for package in packages:
        assert f'COPY {package} ' in text, f'{package} is not copied into the image'
    pins = {line.split('==')[0] for line in (ROOT / 'requirements.txt').read_text().splitlines()
            if '==' in line and not line.startswith('#')}
    pip_only = re.search(r"grep -E '\^\(([^)]*)\)==", text).group(1).split('|')
    assert set(pip_only) <= pins
    assert (ROOT / 'docker' / 'entrypoint.sh').read_text().startswith('#!/usr/bin/env bash')


# ---- what the launch files do (issue 22, fault 5), without a launch install ------------------
# No `launch` package here: the files are loaded against a recording stand-in of launch and
# launch_ros (every class records its arguments), then their own functions are called.

class _Recorded:
    """A launch entity or substitution: its class name and the arguments it was given."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs

    def perform(self, context):            # LaunchConfiguration(name).perform(context)
        return context[self.args[0]]

    def __repr__(self):
        return f'{type(self).__name__}{self.args}{self.kwargs}'


class _FakeModule(types.ModuleType):
    def __getattr__(self, name):
        if name.startswith('__'):
            raise AttributeError(name)
        cls = type(name, (_Recorded,), {})
        setattr(self, name, cls)
        return cls


FAKE_LAUNCH_MODULES = ('launch', 'launch.actions', 'launch.conditions',
                       'launch.event_handlers', 'launch.launch_description_sources',
                       'launch.substitutions', 'launch_ros', 'launch_ros.actions',
                       'launch_ros.substitutions')


@pytest.fixture
def load_launch(monkeypatch):
    """Return load(filename) -> (module, LaunchDescription stand-in)."""
    for name in FAKE_LAUNCH_MODULES:
        monkeypatch.setitem(sys.modules, name, _FakeModule(name))

    def load(filename):
        spec = importlib.util.spec_from_file_location(
            f'launch_file_{filename.split(".")[0]}', BRINGUP / 'launch' / filename)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module, module.generate_launch_description()
    return load


def _entities(description, kind):
    return [e for e in description.args[0] if type(e).__name__ == kind]


def _default(description, name):
    arg = next(a for a in _entities(description, 'DeclareLaunchArgument') if a.args[0] == name)
    return arg.kwargs['default_value']


def test_sim_launch_creates_the_key_file_it_names_by_default(load_launch, tmp_path, monkeypatch):
    module, description = load_launch('sim.launch.py')
    default = _default(description, 'key_file')
    assert default.startswith('~/'), 'the default key must be per user, as the demo creates it'
    monkeypatch.setenv('HOME', str(tmp_path))
    (create,) = _entities(description, 'OpaqueFunction')
    entities = description.args[0]
    sim = next(e for e in entities if type(e).__name__ == 'Node')
    assert entities.index(create) < entities.index(sim), 'the key must exist before the sim'
    (set_key,) = create.kwargs['function']({'key_file': default})
    key = tmp_path / default[2:]
    assert set_key.args == ('key_file', str(key))           # the nodes get the expanded path
    assert key.stat().st_size == 32 and key.stat().st_mode & 0o777 == 0o600
    before = key.read_bytes()
    create.kwargs['function']({'key_file': default})        # the next launch keeps it
    assert key.read_bytes() == before


def test_sim_launch_shuts_down_when_a_stack_node_exits(load_launch):
    module, description = load_launch('sim.launch.py')
    (handler,) = _entities(description, 'RegisterEventHandler')
    (on_exit,) = handler.args
    assert type(on_exit).__name__ == 'OnProcessExit' and 'target_action' not in on_exit.kwargs
    callback = on_exit.kwargs['on_exit']
    stack = {n[1] for f in LAUNCH_FILES for n in launch_nodes(f)} - {'foxglove_bridge', 'record'}
    assert stack == set(module.REQUIRED)
    for name in module.REQUIRED:
        event = types.SimpleNamespace(action=types.SimpleNamespace(node_executable=name),
                                      process_name=f'{name}-1', returncode=-9)
        (shutdown,) = callback(event, None)
        assert type(shutdown).__name__ == 'Shutdown'
        assert shutdown.kwargs['reason'] == f'{name} exited with code -9'
    for name in ('foxglove_bridge', 'record'):               # optional: may exit alone
        event = types.SimpleNamespace(action=types.SimpleNamespace(node_executable=name),
                                      process_name=name, returncode=1)
        assert callback(event, None) is None


def test_robot_launch_drivers_are_required_and_the_lidar_reads_its_own_yaml(load_launch):
    _, description = load_launch('robot.launch.py')
    nodes = _entities(description, 'Node')
    assert {n.kwargs['executable'] for n in nodes} == {'ld_oem_driver', 'base_driver'}
    for node in nodes:
        assert type(node.kwargs['on_exit']).__name__ == 'Shutdown', node.kwargs['executable']
    path = _default(description, 'lidar_params_file')        # PathJoinSubstitution([...])
    share, *parts = path.args[0]
    assert share.args == ('aslam_lidar_driver',) and parts == ['config', 'ld_oem_driver.yaml']
    own = yaml.safe_load((ROOT / 'aslam_lidar_driver' / 'config' / 'ld_oem_driver.yaml')
                         .read_text())['ld_oem_driver']['ros__parameters']
    demo = yaml.safe_load((BRINGUP / 'config' / 'ld_oem_driver.yaml').read_text())
    assert own['motor_hz'] != demo['ld_oem_driver']['ros__parameters']['motor_hz']
