"""`ros2 run aslam_bringup demo`: one exploration in simulation, end to end, with a report.

Starts the whole stack as separate processes on a ROS domain of its own (sim with the LD-OEM
emulator on a free TCP port and the base firmware on a pty, ld_oem_driver, base_driver, slam,
frontier, planner, explorer, plus the bag recorder and the Foxglove bridge), sends one Explore
goal, prints progress, waits for the result, stops everything (SIGINT, then SIGKILL), and
writes OUT/: report.json, report.png, map.pgm/yaml, trajectory.tum, ground_truth.tum, run.json,
logs/ and bag/.

However the run ends, the robot is stopped first (the Explore goal cancelled, the base's
FollowPath goals cancelled, the true robot seen standing) and OUT/ is written, with the map
the explorer saved, else one SLAM saves now, else the last /map the demo received: on success
(status DONE), a node's death (NODE_DIED, the message names it: 'slam exited with code -9 at
sim t=312.4 s'), Ctrl-C or SIGTERM (INTERRUPTED), the timeout (TIMEOUT). Exit code 0 when the
exploration finished DONE, 130 / 143 after SIGINT / SIGTERM, 2 on bad options, 1 otherwise.

FAULTS (a debug option for bench/bench_faults.py, not in --help): ``--fault
NODE:SIGNAL[:AT_S[:HOLD_S]]`` sends SIGNAL (SIGSTOP, SIGKILL, SIGTERM, SIGINT) to the stack
node NODE once the robot moves AT_S simulated seconds (default 30) into the exploration; a
SIGSTOP is followed by SIGCONT after HOLD_S wall seconds (default 25). run.json ``fault`` and
``pids`` record what was signalled, its pid and the sim times.
"""

import argparse
import datetime
import json
import math
import os
import pathlib
import signal
import sys
import time

from aslam_bringup import processes
from aslam_bringup import scenario as scenarios

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent    # repo root (symlink install)
STACK = (   # name (= config file stem), package, executable
    ('sim', 'aslam_sim', 'sim'),
    ('ld_oem_driver', 'aslam_lidar_driver', 'ld_oem_driver'),
    ('base_driver', 'aslam_base_lora', 'base_driver'),
    ('slam', 'aslam_slam', 'slam'),
    ('frontier', 'aslam_frontier', 'frontier'),
    ('planner', 'aslam_planner', 'planner'),
    ('explorer', 'aslam_explorer', 'explorer'),
)
NODE_NAMES = tuple(name for name, _, _ in STACK)
DEFAULT_SPEED = 2.0
SPEED_RANGE = (0.0, 20.0)       # (exclusive, inclusive]: sim seconds per wall second
MAX_ITERATIONS = 10_000
MAX_WALL_S = 7 * 24 * 3600.0
SEED_MAX = 2 ** 31 - 1
DOMAIN_MAX = 232                # the largest ROS_DOMAIN_ID Linux ports allow
REACH_TOLERANCE_M = 0.45        # explorer arrival tolerance (0.3 m) + localisation slack
DISCOVERY_SETTLE_S = 1.5        # after the stack looks ready, before the Explore goal
FAULT_SIGNALS = ('SIGSTOP', 'SIGKILL', 'SIGTERM', 'SIGINT')
STOPPED_MPS = 0.02              # the robot counts as stopped below this true speed
RESULT_RETRY_S = 10.0           # the explorer says it ended, no result this long: ask again


class NodeDiedError(RuntimeError):
    """A node of the stack exited during the run."""

    def __init__(self, name, code, sim_t, tail):
        at = f' at sim t={sim_t:.1f} s' if sim_t is not None else ''
        super().__init__(f'{name} exited with code {code}{at}')
        self.name, self.code, self.tail = name, code, tail


class Interrupted(BaseException):
    """SIGINT or SIGTERM to the demo: wind down, write everything, exit 130 / 143."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad option in one line (exit code 2), without the usage."""

    def error(self, message):
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def _in_range(low, high, kind=float, low_open=False):
    """Return an argparse type: kind(text) within [low, high] ((low, high] if low_open)."""
    fmt = 'd' if kind is int else 'g'

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
        ok = math.isfinite(value) and (low < value if low_open else low <= value) \
            and value <= high
        if not ok:
            bracket = '(' if low_open else '['
            raise argparse.ArgumentTypeError(f'must be in {bracket}{low:{fmt}}, {high:{fmt}}], '
                                             f'got {text}')
        return value
    return parse


def _finite(text):
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be a finite number, got {text}')
    return value


def parse_args(argv):
    """Parse and check every option (exit code 2 and one line naming a bad one)."""
    from aslam_frontier.core.strategies import STRATEGIES
    p = _Parser(prog='demo', description=__doc__.splitlines()[0])
    p.add_argument('--world', default='paper_corridor',
                   help='built-in world name or a nav2 map YAML (default paper_corridor)')
    p.add_argument('--start', nargs=3, type=_finite, metavar=('X', 'Y', 'YAW'),
                   help="start pose in the world frame (default: the world's own, or the "
                        'free cell nearest the centre of a map YAML)')
    p.add_argument('--aoi', nargs=4, type=_finite, metavar=('XMIN', 'XMAX', 'YMIN', 'YMAX'),
                   help="area of interest (default: the built-in world's, or the whole map)")
    p.add_argument('--strategy', default='paper', choices=STRATEGIES,
                   help=f'goal selection: {" | ".join(STRATEGIES)} (default paper)')
    p.add_argument('--seed', type=_in_range(0, SEED_MAX, int), default=0,
                   help=f'seed of the simulator and k-means, 0..{SEED_MAX}')
    p.add_argument('--speed', type=_in_range(*SPEED_RANGE, low_open=True),
                   default=DEFAULT_SPEED,
                   help=f'simulated seconds per wall second, in ({SPEED_RANGE[0]:g}, '
                        f'{SPEED_RANGE[1]:g}] (default {DEFAULT_SPEED}; the nodes run in wall '
                        'time, so a loaded machine drops scans well before the top)')
    p.add_argument('--max-iterations', type=_in_range(1, MAX_ITERATIONS, int),
                   default=50, help=f"the paper's k, 1..{MAX_ITERATIONS} (default 50)")
    p.add_argument('--out', help='output directory (default runs/<timestamp>)')
    p.add_argument('--no-bag', action='store_true', help='do not record OUT/bag/')
    p.add_argument('--no-bridge', action='store_true', help='do not start the Foxglove bridge')
    p.add_argument('--timeout', type=_in_range(0, MAX_WALL_S, low_open=True),
                   default=900.0,
                   help=f'wall seconds allowed to the exploration, up to {MAX_WALL_S:g} '
                        '(default 900)')
    p.add_argument('--startup-timeout', type=_in_range(0, 3600, low_open=True),
                   default=120.0,
                   help='wall seconds allowed for every node to come up, up to 3600 '
                        '(default 120)')
    p.add_argument('--domain', type=_in_range(0, DOMAIN_MAX, int),
                   help=f'ROS_DOMAIN_ID, 0..{DOMAIN_MAX} (default: a free one in 1..99)')
    p.add_argument('--key-file', default='~/.config/aslam/lora.key',
                   help='LoRa link key, created on first run (default ~/.config/aslam/lora.key)')
    p.add_argument('--config-dir', help='parameter YAML directory (default: aslam_bringup/config)')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='extra parameter for one node, e.g. explorer.arrival_tolerance_m=0.4')
    p.add_argument('--fault', type=fault_spec, help=argparse.SUPPRESS)   # debug: see FAULTS
    args = p.parse_args(argv)
    if args.config_dir and not pathlib.Path(args.config_dir).is_dir():
        p.error(f'--config-dir {args.config_dir}: no such directory')
    try:
        extra_params(args.set)
    except ValueError as exc:
        p.error(str(exc))
    return args


def fault_spec(text):
    """Parse --fault NODE:SIGNAL[:AT_S[:HOLD_S]] (see FAULTS in the module docstring)."""
    parts = text.split(':')
    names = [n for n, _, _ in STACK]
    try:
        node, sig = parts[0], parts[1].upper()
        at_s = float(parts[2]) if len(parts) > 2 else 30.0
        hold_s = float(parts[3]) if len(parts) > 3 else 25.0
    except (IndexError, ValueError):
        raise argparse.ArgumentTypeError(f'{text!r}: expected NODE:SIGNAL[:AT_S[:HOLD_S]]') \
            from None
    if node not in names or sig not in FAULT_SIGNALS or len(parts) > 4 \
            or not (at_s >= 0 and hold_s >= 0):
        raise argparse.ArgumentTypeError(
            f'{text!r}: NODE one of {", ".join(names)}, SIGNAL one of '
            f'{", ".join(FAULT_SIGNALS)}, AT_S and HOLD_S >= 0')
    return {'node': node, 'signal': sig, 'at_s': at_s, 'hold_s': hold_s}


def config_dir(explicit=None):
    """Return the folder of the per-node parameter YAML files."""
    if explicit:
        return pathlib.Path(explicit)
    source = ROOT / 'aslam_bringup' / 'config'      # symlink install: the files being edited
    if source.is_dir() and any(source.glob('*.yaml')):
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        shared = pathlib.Path(get_package_share_directory('aslam_bringup')) / 'config'
        if shared.is_dir() and any(shared.glob('*.yaml')):
            return shared
    except (ImportError, LookupError, ValueError):
        pass
    return ROOT / 'aslam_bringup' / 'config'


def extra_params(settings):
    """Parse --set NODE.PARAM=VALUE into {node: {param: value}} (values read as YAML)."""
    import yaml
    out = {}
    for item in settings:
        key, sep, value = item.partition('=')
        node, dot, name = key.partition('.')
        if not sep or not dot or not name:
            raise ValueError(f'--set {item!r}: expected NODE.PARAM=VALUE')
        if node not in NODE_NAMES:
            raise ValueError(f'--set {item!r}: no node {node!r} (nodes: {", ".join(NODE_NAMES)})')
        try:
            out.setdefault(node, {})[name] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f'--set {item!r}: the value is not YAML: '
                             f'{" ".join(str(exc).split())}') from None
    return out


class Demo:
    """One run: processes, the monitor node, the Explore goal, files in out."""

    def __init__(self, args, scenario, world, out):
        self.args, self.scenario, self.world, self.out = args, scenario, world, out
        self.configs = config_dir(args.config_dir)
        self.extra = extra_params(args.set)
        self.group = None
        self.context = self.monitor = self.executor = None
        self.save_client = None
        self.explore_handle = self.result_future = None
        self.meta = {}
        self.fault = {}                 # --fault: what was done, when (sim s), to which pid

    def say(self, text):
        print(f'[demo] {text}', flush=True)

    # ---- processes ----------------------------------------------------------------------------

    def prefix(self, package):
        return processes.package_prefix(package, ROOT / 'install')

    def node_params(self, name, specific):
        params = {'use_sim_time': True, **specific, **self.extra.get(name, {})}
        yaml_path = self.configs / f'{name}.yaml'
        return (yaml_path if yaml_path.is_file() else None), params

    def start_stack(self, domain):
        a, s = self.args, self.scenario
        key = processes.ensure_key_file(a.key_file)
        lidar_port = processes.free_tcp_port()
        base_link = self.out / 'base_pty'
        if base_link.is_symlink() or base_link.exists():
            base_link.unlink()
        specific = {
            'sim': {'world': s.world_arg, 'seed': a.seed, 'speed': float(a.speed),
                    'start_pose': list(s.start_pose), 'lidar_port': lidar_port,
                    'base_port': str(base_link), 'key_file': str(key),
                    'robot_radius_m': s.robot_radius_m},
            'ld_oem_driver': {'host': '127.0.0.1', 'port': lidar_port},
            'base_driver': {'port': str(base_link), 'key_file': str(key)},
            'slam': {'initial_pose': list(s.start_pose)},
            'frontier': {'seed': a.seed},
        }
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), RCUTILS_COLORIZED_OUTPUT='0',
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        # Fast DDS defaults lose best-effort /scan samples while a large /map goes out; the
        # large-message profile fixes that (a profile the user set already wins).
        profile = (pathlib.Path(self.prefix('aslam_tools')) / 'share' / 'aslam_tools' / 'config'
                   / 'fastdds_large_messages.xml')
        if profile.is_file():
            env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(profile))
            os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(profile))  # the monitor
        self.group = processes.ProcessGroup(self.out / 'logs', env)
        for name, package, exe in STACK:
            yaml_path, params = self.node_params(name, specific.get(name, {}))
            cmd = processes.node_command(self.prefix(package), package, exe, yaml_path, params)
            self.group.start(name, cmd)
            if name == 'sim':       # the base driver opens the pty the emulator links
                self.wait(lambda: base_link.exists(), 30.0, 'the base emulator pty')
        if not a.no_bag:
            custom = [f'{k}={v}' for k, v in (('world', s.name), ('strategy', a.strategy),
                                              ('seed', a.seed))]
            self.group.start('record', processes.node_command(
                self.prefix('aslam_tools'), 'aslam_tools', 'record',
                params={'use_sim_time': True},
                args=['-o', str(self.out / 'bag'), '--all', '--custom-data', *custom]))
        if not a.no_bridge:
            port = processes.free_tcp_port(preferred=8765)
            self.group.start('foxglove_bridge', processes.node_command(
                self.prefix('aslam_tools'), 'aslam_tools', 'foxglove_bridge',
                params={'use_sim_time': True, 'port': port}))
            self.say(f'Foxglove: connect to ws://127.0.0.1:{port} and import the layout '
                     f'{self.configs / "foxglove_layout.json"}')

    def check_processes(self):
        """Raise NodeDiedError naming the first node of the stack that exited."""
        essential = [p for p in self.group.dead() if p.name not in processes.OPTIONAL]
        if essential:
            p = essential[0]
            raise NodeDiedError(p.name, p.proc.returncode, self.sim_time(), p.tail(15))

    def sim_time(self):
        return self.monitor.sim_time if self.monitor is not None else None

    def alive(self, name):
        proc = self.group.get(name) if self.group is not None else None
        return proc is not None and proc.alive()

    def wait(self, predicate, timeout_s, what):
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if self.group is not None:
                self.check_processes()
            if time.monotonic() > deadline:
                raise TimeoutError(f'no {what} after {timeout_s:g} s')
            if self.executor is not None:
                self.spin_once(0.1)
            else:
                time.sleep(0.1)

    def spin_for(self, seconds):
        """Keep the ROS side going for this long (a pause that still takes messages)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once(0.1)

    # ---- ROS side -----------------------------------------------------------------------------

    def start_monitor(self, domain):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from aslam_bringup.run_monitor import RunMonitor
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.monitor = RunMonitor(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.monitor)

    def wait_ready(self):
        from aslam_msgs.srv import PlanPath, SaveMap, SelectGoal
        m = self.monitor
        clients = {name: m.create_client(srv, name) for name, srv in (
            ('frontier/select_goal', SelectGoal), ('planner/plan_path', PlanPath),
            ('slam/save_map', SaveMap))}
        self.save_client = clients['slam/save_map']

        def missing():
            gone = [n for n, c in clients.items() if not c.service_is_ready()]
            return gone + ([] if m.explore.server_is_ready() else ['explore (action)'])
        try:
            self.wait(lambda: not missing() and m.status is not None,
                      self.args.startup_timeout, 'ready stack')
        except TimeoutError:
            gone = missing() + ([] if m.status is not None else ['exploration/status'])
            raise TimeoutError(f'stack not ready after {self.args.startup_timeout:g} s; '
                               f'missing: {", ".join(gone)}') from None
        # Ready on our side is not ready on theirs: Fast DDS drops a service response the
        # server sends before it has matched the client's reader. Let discovery settle.
        self.spin_for(DISCOVERY_SETTLE_S)

    def explore(self):
        """Send the goal, print progress, return (status name, message, result or None)."""
        from aslam_msgs.action import Explore
        from aslam_msgs.msg import ExplorationStatus
        a, s, m = self.args, self.scenario, self.monitor
        goal = Explore.Goal(use_aoi=True, aoi_x_min=s.aoi[0], aoi_x_max=s.aoi[1],
                            aoi_y_min=s.aoi[2], aoi_y_max=s.aoi[3],
                            max_iterations=a.max_iterations, strategy=a.strategy,
                            save_map_path=str(self.out / 'map'))
        handle = self.send_explore_goal(goal)
        if not handle.accepted:
            return 'REJECTED', 'the explorer rejected the Explore goal', None
        self.meta['sim_start_s'] = m.sim_time
        m.coverage_timeline.clear()             # keep the exploration itself only
        result_future = handle.get_result_async()
        self.explore_handle, self.result_future = handle, result_future
        accepted_at = time.monotonic()
        deadline = accepted_at + a.timeout
        shown, last_print, ended_at = None, 0.0, None
        ended = (ExplorationStatus.DONE, ExplorationStatus.ABORTED, ExplorationStatus.FAILED)
        while not result_future.done():
            self.spin_once(0.1)
            self.inject_fault()
            self.check_processes()
            # a result response lost by DDS (seen after the explorer was frozen and its
            # participant dropped): the run ended, so ask for the result again
            if m.status is not None and m.status.state in ended and m.status_wall > accepted_at:
                ended_at = ended_at or time.monotonic()
                if time.monotonic() - ended_at > RESULT_RETRY_S:
                    self.say(f'the exploration ended {RESULT_RETRY_S:g} s ago but its result '
                             'has not come: asking for it again')
                    result_future = self.result_future = handle.get_result_async()
                    ended_at = time.monotonic()
            else:
                ended_at = None
            m.sample_coverage(self.world, s.aoi, s.start_pose[:2], s.robot_radius_m,
                              only_new=True)
            st = m.status
            if st is not None:
                key = (st.iteration, st.state)
                if key != shown or time.monotonic() - last_print > 15.0:
                    shown, last_print = key, time.monotonic()
                    self.say(f'sim {m.sim_time or 0.0:7.1f} s  iteration {st.iteration}/'
                             f'{st.max_iterations}  {st.state_name:<14} coverage '
                             f'{st.coverage_pct:6.2f} %  {st.distance_m:6.1f} m  goal '
                             f'({st.goal.x:.2f}, {st.goal.y:.2f})  {st.message}')
            if time.monotonic() > deadline:
                self.say(f'timeout after {a.timeout:g} s: cancelling')
                cancel = handle.cancel_goal_async()
                try:
                    self.wait(result_future.done, RESULT_RETRY_S, 'result after cancelling')
                except TimeoutError:            # lost, as above: ask again
                    result_future = self.result_future = handle.get_result_async()
                    self.wait(result_future.done, 20.0, 'result after cancelling')
                del cancel
                r = result_future.result().result
                return 'TIMEOUT', f'exploration timed out after {a.timeout:g} s', r
        r = result_future.result().result
        names = {v: k for k, v in vars(ExplorationStatus).items()
                 if k.isupper() and isinstance(v, int)}
        return names.get(r.status, str(r.status)), r.message, r

    def inject_fault(self):
        """--fault: signal one node once the robot moves AT_S sim s into the exploration.

        SIGSTOP is followed by SIGCONT HOLD_S wall seconds later. What was done lands in
        run.json ``fault`` (the sim times let bench_faults measure the time to stop).
        """
        spec, f, m = self.args.fault, self.fault, self.monitor
        if spec is None:
            return
        from aslam_msgs.msg import ExplorationStatus
        if not f:
            start = self.meta.get('sim_start_s')
            if (start is None or m.sim_time is None or m.sim_time - start < spec['at_s']
                    or m.status is None or m.status.state != ExplorationStatus.MOVING):
                return
            proc = self.group.get(spec['node'])
            proc.signal(getattr(signal, spec['signal']))
            f.update(node=spec['node'], signal=spec['signal'], pid=proc.pid,
                     at_sim_s=m.sim_time, hold_s=spec['hold_s'], wall=time.monotonic())
            self.say(f"fault: {spec['signal']} to {spec['node']} (pid {proc.pid}) at sim "
                     f't={m.sim_time:.1f} s')
        elif f['signal'] == 'SIGSTOP' and 'resumed_sim_s' not in f \
                and time.monotonic() - f['wall'] >= f['hold_s']:
            self.resume_fault()

    def resume_fault(self):
        """SIGCONT the node a --fault SIGSTOPped, if it is still stopped."""
        f = self.fault
        if f.get('signal') == 'SIGSTOP' and 'resumed_sim_s' not in f:
            self.group.get(f['node']).signal(signal.SIGCONT)
            f['resumed_sim_s'] = self.sim_time()
            f['stopped_wall_s'] = round(time.monotonic() - f['wall'], 3)
            self.say(f"fault: SIGCONT to {f['node']} after {f['stopped_wall_s']:.1f} s")

    def send_explore_goal(self, goal, attempts=3, answer_timeout_s=15.0):
        """Send the Explore goal; return its handle once the explorer has answered.

        Fast DDS can drop a service response when the server has not yet matched the
        client's reader ("failed to send response (timeout)" in the explorer's log): the
        goal is then running but its answer never comes. After answer_timeout_s the goal is
        cancelled by its id, the explorer is given time to go idle, and it is sent again.
        """
        import uuid

        from rclpy.action.client import ClientGoalHandle
        from unique_identifier_msgs.msg import UUID

        from aslam_msgs.action import Explore
        from aslam_msgs.msg import ExplorationStatus
        idle = tuple(getattr(ExplorationStatus, name)
                     for name in ('IDLE', 'DONE', 'ABORTED', 'FAILED'))
        m = self.monitor

        def wait_idle(since):
            # a status sent after `since` that shows the explorer idle (bounded: 30 s)
            try:
                self.wait(lambda: m.status_wall > since and m.status.state in idle, 30.0,
                          'idle explorer')
            except TimeoutError:
                pass                # the resend's answer says whether it is free
        for attempt in range(1, attempts + 1):
            goal_id = UUID(uuid=list(uuid.uuid4().bytes))
            sent = m.explore.send_goal_async(goal, goal_uuid=goal_id)
            try:
                self.wait(sent.done, answer_timeout_s, 'answer to the Explore goal')
            except TimeoutError:
                if attempt == attempts:
                    raise
            else:
                handle = sent.result()
                if handle.accepted or attempt == 1 or attempt == attempts:
                    return handle
                # a retry refused: the cancelled goal is still winding down
                self.say('the explorer refused the resent goal (still busy): waiting for it')
                wait_idle(time.monotonic())
                continue
            self.say(f'no answer to the Explore goal after {answer_timeout_s:g} s (a lost '
                     f'DDS response?): cancelling it and sending it again ({attempt + 1}/'
                     f'{attempts})')
            accepted = Explore.Impl.SendGoalService.Response(accepted=True)
            cancelled_at = time.monotonic()
            cancel = ClientGoalHandle(m.explore, goal_id, accepted).cancel_goal_async()
            try:
                self.wait(cancel.done, 10.0, 'answer to the cancel request')
            except TimeoutError:
                pass                # that answer can be lost too: the status tells
            wait_idle(cancelled_at)
            self.wait(lambda: m.explore.server_is_ready(), 10.0, 'explore action server')
        raise TimeoutError('no answer to the Explore goal')

    # ---- the end of a run, however it ended ---------------------------------------------------

    def wind_down(self, result):
        """Stop the base, end the exploration and keep a map; bounded; return the result.

        Runs after success, a dead node, a signal or a timeout. The Explore goal still
        active is cancelled (the explorer stops the base); every FollowPath goal is cancelled
        at the base driver too (the explorer may be the one that died); the demo then waits
        for the true robot to stand still so the trajectory holds the stop.
        """
        if self.monitor is None:
            return result
        self.resume_fault()
        future = self.result_future
        if future is not None and not future.done() and self.alive('explorer'):
            self.say('cancelling the exploration')
            self.explore_handle.cancel_goal_async()
            if self.alive('base_driver'):       # the base stops now, whatever the explorer does
                self.monitor.cancel_all_follow_goals()
            # the explorer saves the map before it answers: a SLAM that just died still looks
            # alive to DDS, so allow its save_timeout_s (30 sim s by default) to run out
            self.wait_quietly(future.done, min(30.0, 30.0 / self.args.speed + 5.0))
        if future is not None and future.done() and result is None:
            result = future.result().result
        if self.alive('base_driver'):
            self.monitor.cancel_all_follow_goals()
        if self.alive('sim'):
            self.wait_quietly(lambda: self.monitor.robot_stopped(stopped_mps=STOPPED_MPS), 10.0)
        self.spin_quietly(1.0)                 # the last poses and collision count
        return result

    def keep_map(self, result):
        """Return the map YAML of the run: the explorer's, else SLAM's save, else the monitor's.

        The monitor keeps the last /map it received, so a run whose SLAM died still has the
        map the timeline was computed from.
        """
        map_yaml = result.map_yaml_path if result is not None else ''
        if map_yaml and pathlib.Path(map_yaml).is_file():
            return map_yaml, 'explorer'
        if self.alive('slam'):
            map_yaml = self.save_map_fallback()
            if map_yaml:
                return map_yaml, 'slam'
        msg = self.monitor.map_msg if self.monitor is not None else None
        if msg is None or msg.info.width == 0:
            return '', 'none'
        import numpy as np

        from aslam_common import map_io
        info = msg.info
        data = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width)
        path = map_io.save_map(str(self.out / 'map'), data, info.resolution,
                               (info.origin.position.x, info.origin.position.y))
        return path, 'last /map'

    def save_map_fallback(self):
        from aslam_msgs.srv import SaveMap
        if self.save_client is None or not self.save_client.service_is_ready():
            return ''
        future = self.save_client.call_async(SaveMap.Request(path=str(self.out / 'map')))
        if not self.wait_quietly(future.done, 20.0):
            return ''
        return future.result().yaml_path if future.result().success else ''

    def wait_quietly(self, predicate, timeout_s):
        """Spin until predicate() or timeout_s; return predicate(); no dead-node checks."""
        deadline = time.monotonic() + timeout_s
        while not predicate() and time.monotonic() < deadline:
            self.spin_once(0.1)
        return predicate()

    def spin_quietly(self, seconds):
        self.wait_quietly(lambda: False, seconds)

    # ---- the run ------------------------------------------------------------------------------

    def run(self):
        """Run the exploration; write OUT/ whatever happened; return the exit code."""
        a, s = self.args, self.scenario
        lease = processes.DomainLease(a.domain)
        wall_start = time.monotonic()
        status, message, result, interrupted = 'ERROR', '', None, None
        try:
            self.say(f'ROS_DOMAIN_ID={lease.domain} (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST); '
                     f'world {s.name}, start {s.start_pose}, aoi {s.aoi}, strategy '
                     f'{a.strategy}, seed {a.seed}, speed {a.speed:g}; output {self.out}')
            self.start_stack(lease.domain)
            self.start_monitor(lease.domain)
            self.wait_ready()
            self.say(f'stack ready after {time.monotonic() - wall_start:.1f} s: exploring')
            self.meta['explore_wall'] = time.monotonic()
            status, message, result = self.explore()
            self.say(f'exploration {status}: {message}')
        except NodeDiedError as exc:
            status, message = 'NODE_DIED', str(exc)
            self.say(f'error: {message}; last output:\n{exc.tail}')
        except (RuntimeError, TimeoutError, OSError) as exc:
            message = str(exc)
            self.say(f'error: {message}')
        except Interrupted as exc:
            interrupted = exc.signum
            t = self.sim_time()
            status = 'INTERRUPTED'
            message = f'interrupted by {exc}' + (f' at sim t={t:.1f} s' if t is not None else '')
            self.say(f'{message}: stopping the robot, then writing the report')
        saved_by = 'none'
        with _signals_deferred():              # a second Ctrl-C must not lose the report
            try:
                result = self.wind_down(result)
                if 'explore_wall' in self.meta:
                    self.meta['wall_duration_s'] = time.monotonic() - self.meta['explore_wall']
                self.meta['sim_end_s'] = self.sim_time()
                map_yaml, saved_by = self.keep_map(result)
                if map_yaml and pathlib.Path(map_yaml).resolve() != (self.out / 'map.yaml'):
                    self.say(f'map saved at {map_yaml}, not at OUT/map.yaml')
                if self.monitor is not None:
                    self.monitor.sample_coverage(self.world, s.aoi, s.start_pose[:2],
                                                 s.robot_radius_m, only_new=True)
            except Exception as exc:  # noqa: BLE001 - the files below are written regardless
                self.say(f'winding down failed: {exc!r}')
            finally:
                if self.group is not None:
                    codes = self.group.stop(grace_s=10.0)
                    self.say('stopped: ' + ', '.join(f'{k} ({v})' for k, v in codes.items()))
                lease.release()
            report = self.write_outputs(status, message, result, saved_by, wall_start)
        self.say(f"report: {self.out / 'report.json'}: {report['status']}, coverage "
                 f"{report['coverage_pct']:.2f} % of the AOI ({report['unknown_cells']} of "
                 f"{report['aoi_cells']} cells unknown), {report['iterations']} iterations, "
                 f"{report['path_length_m']:.1f} m, collisions {report['collisions']}, ATE "
                 f"{report['ate_rmse_m']} m, {report['total_wall_s']:.0f} s wall; map from "
                 f'{saved_by}')
        if interrupted is not None:
            return 128 + interrupted
        return 0 if status == 'DONE' else 1

    def write_outputs(self, status, message, result, saved_by, wall_start):
        """Write trajectory.tum, ground_truth.tum, run.json and the report; return the report."""
        from aslam_slam import evaluation
        from aslam_tools import run_report
        a, s, m = self.args, self.scenario, self.monitor
        if m is not None:
            evaluation.write_tum(str(self.out / 'trajectory.tum'), m.trajectory)
            evaluation.write_tum(str(self.out / 'ground_truth.tum'), m.ground_truth)
        sim_s = None
        if self.meta.get('sim_start_s') is not None and self.meta.get('sim_end_s') is not None:
            sim_s = self.meta['sim_end_s'] - self.meta['sim_start_s']
        st = m.status if m is not None else None      # the last status, when no result came
        final = result if result is not None else st

        def number(name, kind=float):
            return kind(getattr(final, name)) if final is not None else None
        run = {
            'world': s.name, 'world_path': s.world_arg if s.world_arg != s.name else None,
            'strategy': a.strategy, 'seed': a.seed, 'status': status, 'message': message,
            'iterations': number('iteration' if result is None else 'iterations', int) or 0,
            'scans_integrated': number('scans_integrated', int) or 0,
            'sim_duration_s': sim_s, 'wall_duration_s': self.meta.get('wall_duration_s'),
            'collisions': m.collisions if m is not None else None,
            'aoi': list(s.aoi), 'start_pose': list(s.start_pose),
            'robot_radius_m': s.robot_radius_m, 'speed': a.speed,
            'explorer_coverage_pct': number('coverage_pct'),
            'odometry_distance_m': number('distance_m'),
            'exploration_path_m': m.exploration_path_m if m is not None else None,
            'goals': m.goals(REACH_TOLERANCE_M) if m is not None else [],
            'coverage_timeline': m.coverage_timeline if m is not None else [],
            'truth_coverage_timeline': m.truth_coverage_timeline if m is not None else [],
            'pauses': m.pauses if m is not None else [],
            'map_saved_by': saved_by,
            'sim_start_s': self.meta.get('sim_start_s'), 'sim_end_s': self.meta.get('sim_end_s'),
            'pids': self.group.pids() if self.group is not None else {},
            'exit_codes': self.group.exit_codes() if self.group is not None else {},
            'total_wall_s': time.monotonic() - wall_start,
        }
        if self.fault:
            run['fault'] = {k: v for k, v in self.fault.items() if k != 'wall'}
        (self.out / 'run.json').write_text(json.dumps(run, indent=2) + '\n')
        report = run_report.build_report(run_report.load_run_dir(self.out), world=self.world)
        report.update(total_wall_s=round(run['total_wall_s'], 1), map_saved_by=saved_by,
                      **({'fault': run['fault']} if self.fault else {}))
        return run_report.write_report(self.out, run_report.load_run_dir(self.out), report)

    def spin_once(self, timeout_s):
        """Spin the monitor's executor once; a signal that arrived inside it ends the run.

        The SIGINT/SIGTERM handler raises Interrupted wherever Python runs. Inside rclpy's
        C++ (a message being converted) pybind11 replaced it with a TypeError, sometimes
        with no cause to unwrap ('Unable to convert call argument'), so while the executor
        spins the handler only notes the signal, and it is raised here once spin returns.
        """
        _LATCH.in_ros = True
        try:
            self.executor.spin_once(timeout_sec=timeout_s)
        finally:
            _LATCH.in_ros = False
        if _LATCH.pending is not None:
            signum, _LATCH.pending = _LATCH.pending, None
            raise Interrupted(signum)

    def close(self):
        if self.context is not None:
            self.executor.shutdown()
            self.monitor.destroy_node()
            self.context.try_shutdown()


class _Latch:
    in_ros = False          # the monitor's executor is spinning: raise after it returns
    pending = None


_LATCH = _Latch()


def _raise_interrupted(signum, _frame):
    if _LATCH.in_ros:
        _LATCH.pending = signum
        return
    raise Interrupted(signum)


class _signals_deferred:    # noqa: N801 (used as a context manager, like contextlib's)
    """Within: SIGINT/SIGTERM are noted, not raised, so the report is always written."""

    def __enter__(self):
        def note(signum, _frame):
            print(f'[demo] {signal.Signals(signum).name}: already stopping, writing the '
                  'report first', flush=True)
        self.old = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc):
        for sig, handler in self.old.items():
            signal.signal(sig, handler)
        return False


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        scenario, world = scenarios.resolve(args.world, args.start, args.aoi)
        extra_params(args.set)
        processes.ensure_key_file(args.key_file)    # created 0600; a readable one: exit 2
    except ValueError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        if args.out:        # a report saying why nothing ran (exit code 2: bad input)
            fit = isinstance(exc, scenarios.RobotDoesNotFitError)
            report = {'world': args.world, 'status': 'ROBOT_DOES_NOT_FIT' if fit else 'BAD_INPUT',
                      'message': str(exc), 'exit_code': 2}
            if fit:
                report.update(max_clearance_m=exc.found_m, needed_clearance_m=exc.needed_m)
            pathlib.Path(args.out).mkdir(parents=True, exist_ok=True)
            (pathlib.Path(args.out) / 'report.json').write_text(json.dumps(report, indent=2))
        return 2
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = pathlib.Path(args.out or pathlib.Path('runs') / stamp).resolve()
    out.mkdir(parents=True, exist_ok=True)
    # SIGINT and SIGTERM end the run the same way: robot stopped, files written, 130 / 143
    signal.signal(signal.SIGINT, _raise_interrupted)
    signal.signal(signal.SIGTERM, _raise_interrupted)
    demo = Demo(args, scenario, world, out)
    try:
        return demo.run()
    finally:
        demo.close()


if __name__ == '__main__':
    sys.exit(main())
