"""One exploration in lockstep: the job dict, the sim-time loop, the run directory.

``run_job(job)`` builds every piece from the demo's parameters (batch.params), sends the
Explore goal at sim time 0 as the demo does once the stack is up, and steps physics every
PHYSICS_DT_S; every other event fires at its own period on the same sim clock: the link poll
(base_driver poll_period), a scan (1 / ld_oem_driver motor_hz), map->odom (slam
transform_publish_period_s), the map timer (slam map_publish_period_s), the explorer tick
(explorer tick_period_s) and the ground truth (sim ground_truth_rate_hz). Service and action
answers come back one physics step after the request. The run ends with the explorer's
Finished, or when max_sim_s (default: the demo's --timeout at its --speed) has passed.
"""

import hashlib
import math
import pathlib
import signal
import threading
import time

from aslam_base_lora.config import BaseDriverConfig
from aslam_explorer.config import ExplorerConfig, ExplorerNodeConfig
from aslam_frontier.config import FrontierNodeConfig
from aslam_frontier.core.goal_selection import SelectionConfig
from aslam_frontier.core.strategies import STRATEGIES
from aslam_lidar_driver.core.config import DriverConfig
from aslam_planner.config import PlannerNodeConfig
from aslam_planner.core.path_planner import PlannerConfig
from aslam_sim.config import SimConfig
from aslam_sim.people import People
from aslam_slam.config import SlamNodeConfig, SlamParameters

from . import params
from .host import BaseDriverHost
from .output import Recorder, write_outputs
from .sim import WorldSide
from .stack import ExplorerSide, FrontierSide, PlannerSide, SlamSide, TruthSlamSide

PEOPLE_SEED_OFFSET = 6   # the job seed's other streams use seed + 0..5 (sim.WorldSide)
JOB_KEYS = ('world', 'start', 'strategy', 'seed', 'max_iterations', 'out', 'people',
            'ground_truth_pose', 'max_sim_s', 'progress')


def _ticks(period_s, dt_s):
    """Return a period as a whole number (>= 1) of physics steps."""
    return max(1, int(round(period_s / dt_s)))


def check_job(job):
    """Return the job with defaults filled in; ValueError names the first bad key."""
    from aslam_bringup import demo
    unknown = sorted(set(job) - set(JOB_KEYS))
    if unknown:
        raise ValueError(f'job: unknown key {unknown[0]!r}')
    for key in ('world', 'strategy', 'seed', 'max_iterations', 'out'):
        if key not in job:
            raise ValueError(f'job: {key!r} is required')
    defaults = demo.parse_args([])
    j = {'start': None, 'people': 0, 'ground_truth_pose': False,
         'max_sim_s': defaults.timeout * defaults.speed, 'progress': None, **job}
    if j['strategy'] not in STRATEGIES:
        raise ValueError(f"strategy {j['strategy']!r}: not one of {', '.join(STRATEGIES)}")
    for key, low in (('seed', 0), ('max_iterations', 1), ('people', 0)):
        if not isinstance(j[key], int) or isinstance(j[key], bool) or j[key] < low:
            raise ValueError(f'{key} must be an integer >= {low}, got {j[key]!r}')
    if not (isinstance(j['max_sim_s'], (int, float)) and j['max_sim_s'] > 0):
        raise ValueError(f"max_sim_s must be > 0, got {j['max_sim_s']!r}")
    if j['start'] is not None:
        start = tuple(j['start'])
        if len(start) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                      for v in start):
            raise ValueError(f'start needs (x, y, yaw) numbers, got {j["start"]!r}')
        j['start'] = tuple(float(v) for v in start)
    try:
        pathlib.Path(j['out']).mkdir(parents=True, exist_ok=True)
    except (OSError, TypeError) as exc:
        raise ValueError(f"out {j['out']!r}: cannot create it ({exc})") from None
    return j


def run_job(job):
    """Run one exploration (see the module docstring); return the report dict."""
    return BatchRun(check_job(job)).run()


class BatchRun:
    """Every piece of one run, and the loop (see the module docstring)."""

    def __init__(self, job):
        from aslam_bringup import scenario as scenarios
        self.job = job
        j = job
        sc, world = scenarios.resolve(j['world'], j['start'])
        self.scenario, self.world = sc, world
        self.out = pathlib.Path(j['out']).resolve()
        seed = j['seed']
        start = list(sc.start_pose)
        cfg = params.node_configs
        sim = cfg('aslam_sim', 'sim', {
            'world': sc.world_arg, 'seed': seed, 'start_pose': start,
            'robot_radius_m': sc.robot_radius_m})[SimConfig]
        driver = cfg('aslam_lidar_driver', 'ld_oem_driver')[DriverConfig]
        base = cfg('aslam_base_lora', 'base_driver',
                   {'port': 'batch', 'insecure_no_key': True})[BaseDriverConfig]
        slam = cfg('aslam_slam', 'slam', {'initial_pose': start})
        fr = cfg('aslam_frontier', 'frontier', {'seed': seed})
        pl = cfg('aslam_planner', 'planner')
        ex = cfg('aslam_explorer', 'explorer')
        self.sim_cfg, self.slam_node = sim, slam[SlamNodeConfig]
        self.ex_node, self.base_cfg, self.driver_cfg = ex[ExplorerNodeConfig], base, driver
        key = hashlib.sha256(f'aslam-eval-batch-{seed}'.encode()).digest()
        people = None
        if j['people']:
            # PeopleError is a ValueError: a world with no room for a person is bad input
            people = People(world, j['people'], seed=seed + PEOPLE_SEED_OFFSET,
                            avoid_xy=start[:2])
        self.ws = WorldSide(world, tuple(start), sim, driver, base, key, seed, people)
        self.host = BaseDriverHost(self.ws.host, base, self.on_odom)
        core = slam[SlamParameters].to_core()
        if j['ground_truth_pose']:
            fw = self.ws.firmware.odometry
            self.slam = TruthSlamSide(core, slam[SlamNodeConfig],
                                      lambda: (self.ws.body.true_pose, fw.pose))
        else:
            self.slam = SlamSide(core, slam[SlamNodeConfig])
        self.frontier = FrontierSide(fr[SelectionConfig], fr[FrontierNodeConfig])
        self.planner = PlannerSide(pl[PlannerConfig], pl[PlannerNodeConfig])
        self.pending = []
        self.explorer = ExplorerSide(ex[ExplorerConfig], ex[ExplorerNodeConfig],
                                     self.frontier, self.planner, self.slam, self.host,
                                     self.pending.append)
        self.rec = Recorder(world, sc, j)
        self.explorer.on_select = self.rec.on_select
        self.now = 0.0
        self.interrupted = None   # the signal that ended the run early, if one did

    # ---- message fan-out (what the topics connect) ------------------------------------------
    def on_odom(self, stamp, pose, twist):
        self.slam.add_odometry(stamp, pose, twist)
        self.explorer.on_odom(stamp, pose, self.now)

    def publish_map(self):
        msg = self.slam.publish_map(self.now)
        if msg is None:
            return
        self.frontier.on_map(msg)
        self.planner.on_map(msg)
        self.explorer.on_map(msg, self.now)
        self.rec.on_map(msg)

    def scan(self):
        ranges, angles = self.ws.scan()
        result, map_now = self.slam.process_scan(self.now, ranges, angles)
        self.explorer.on_scan(self.now, ranges, angles)
        if result is None:
            return
        if result.keyframe:
            self.explorer.scans_integrated = self.slam.keyframes
        self.rec.on_slam_pose(self.now, result.pose)
        self.explorer.on_slam_pose(self.now, result.pose, self.now)
        self.explorer.on_slam_status(self.now, result)
        if map_now:
            self.publish_map()

    # ---- the loop -----------------------------------------------------------------------------
    def run(self):
        j, dt = self.job, self.ws.dt_s
        say = j['progress'] or (lambda _line: None)
        self.out.mkdir(parents=True, exist_ok=True)
        every = {
            'poll': _ticks(self.base_cfg.poll_period, dt),
            'scan': _ticks(1.0 / self.driver_cfg.motor_hz, dt),
            'tf': _ticks(self.slam_node.transform_publish_period_s, dt),
            'map': _ticks(self.slam_node.map_publish_period_s, dt),
            'tick': _ticks(self.ex_node.tick_period_s, dt),
            'truth': _ticks(1.0 / self.sim_cfg.ground_truth_rate_hz, dt),
        }
        wall0, cpu0 = time.monotonic(), time.process_time()
        max_steps = int(math.ceil(j['max_sim_s'] / dt))
        self.explorer.start(0.0, self.scenario.aoi, j['max_iterations'], j['strategy'],
                            str(self.out / 'map'))
        status, message = 'TIMEOUT', f"exploration not finished after {j['max_sim_s']:g} s " \
                                     'of sim time'
        k = 0
        try:
            status, message = self._loop(k, max_steps, every, wall0, say, status, message)
        except (KeyboardInterrupt, RunInterruptedError) as exc:
            _hold_signals()          # a second Ctrl-C must not cut the files short
            name = getattr(exc, 'name', 'SIGINT')
            status, message = 'INTERRUPTED', f'interrupted by {name} at sim t={self.now:.1f} s'
            self.interrupted = getattr(exc, 'signum', signal.SIGINT)
        sim_s = self.now
        wall_s = time.monotonic() - wall0
        cpu_s = time.process_time() - cpu0
        body = self.ws.body
        self.rec.collisions = body.collisions
        self.rec.people_collisions = body.people_collisions
        self.rec.people_contacts = body.people_contacts
        return write_outputs(self, status, message, sim_s, wall_s, cpu_s)

    def _loop(self, k, max_steps, every, wall0, say, status, message):
        """Step the run until the explorer finishes or max_steps; return (status, message)."""
        shown, dt = None, self.ws.dt_s
        while k <= max_steps:
            self.now = now = round(k * dt, 9)
            pending, self.pending[:] = list(self.pending), []
            for answer in pending:
                answer(now)
            if k % every['poll'] == 0:
                self.ws.step_link(now)
                self.host.poll(now)
            else:
                self.ws.step_link(now)
            if k % every['truth'] == 0:
                self.rec.on_truth(now, self.ws.body.true_pose)
            if k % every['scan'] == 0 and k > 0:
                self.scan()
            if k % every['tf'] == 0:
                tf = self.slam.tf(now)
                if tf is not None:
                    self.host.set_map_odom(tf[1], now)
                    self.explorer.on_tf(*tf)
            if k % every['map'] == 0:
                self.publish_map()
            if k % every['tick'] == 0:
                self.explorer.tick(now)
                self.rec.on_status(now, self.explorer)
                st = self.explorer.core
                key = (st.progress.iteration, st.phase.state)
                if key != shown:
                    shown = key
                    say(f'sim {now:7.1f} s  wall {time.monotonic() - wall0:6.1f} s  iteration '
                        f'{st.progress.iteration}/{st.max_iterations}  '
                        f'{st.phase.state.name:<14} coverage {self.explorer.coverage.pct:6.2f} %')
            if self.explorer.finished is not None:
                fin = self.explorer.finished
                status, message = fin.state.name, fin.message
                break
            self.ws.step_body()
            k += 1
        return status, message


class RunInterruptedError(Exception):
    """A termination signal (SIGTERM) while a run is going: end it and write its files."""

    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum
        self.name = signal.Signals(signum).name


def raise_on_sigterm():
    """Make SIGTERM end a run like Ctrl-C does (the run's files are still written).

    SIGINT gets Python's own handler back too: a shell starts background jobs with SIGINT
    ignored, and Python then leaves it ignored, so Ctrl-C (or kill -INT) would do nothing.
    """
    def handler(signum, _frame):
        raise RunInterruptedError(signum)
    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _hold_signals():
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
