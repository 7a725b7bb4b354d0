"""Run the stack as separate processes, each in its own process group, and stop them cleanly.

Also the few host resources a run needs: a free ROS domain (held by a lock file for the run,
and checked against the DDS port a participant of that domain would bind), a free TCP port,
and the LoRa link key file (32 random bytes, mode 0600, created on first use).
"""

import errno
import fcntl
import os
import pathlib
import random
import secrets
import signal
import socket
import stat
import subprocess
import sys
import time

DOMAIN_RANGE = range(1, 100)        # 0 is everyone's default; tests use 100..229
KEY_BYTES = 32
ROBOT_YAML = 'robot.yaml'           # robot geometry for every node, read before its own YAML
OPTIONAL = ('record', 'foxglove_bridge')    # may exit without ending the run


class ManagedProcess:
    """One child process (own session = own process group) with its output in a log file."""

    def __init__(self, name, cmd, log_path, env):
        self.name = name
        self.cmd = [str(c) for c in cmd]
        self.log_path = pathlib.Path(log_path)
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(self.cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=env, start_new_session=True)

    @property
    def pid(self):
        return self.proc.pid

    def alive(self):
        return self.proc.poll() is None

    def tail(self, lines=20):
        """Return the last lines the process printed."""
        self._log.flush()
        try:
            text = self.log_path.read_text(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])

    def signal(self, sig):
        try:
            os.killpg(self.proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def close_log(self):
        if not self._log.closed:
            self._log.close()


class ProcessGroup:
    """Processes started in order and stopped in reverse: SIGINT, then SIGKILL after grace."""

    def __init__(self, log_dir, env):
        self.log_dir = pathlib.Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = env
        self.procs = []

    def start(self, name, cmd):
        proc = ManagedProcess(name, cmd, self.log_dir / f'{name}.log', self.env)
        self.procs.append(proc)
        return proc

    def dead(self):
        """Return the processes that exited already."""
        return [p for p in self.procs if not p.alive()]

    def get(self, name):
        """Return the process started as name (the last one), or None."""
        return next((p for p in reversed(self.procs) if p.name == name), None)

    def pids(self):
        """Return {name: pid} of every process started."""
        return {p.name: p.pid for p in self.procs}

    def exit_codes(self):
        """Return {name: exit code, None while running}; -N = killed by signal N."""
        return {p.name: p.proc.poll() for p in self.procs}

    def stop(self, names=None, grace_s=10.0):
        """Stop the named processes (default: all, newest first); return {name: exit code}."""
        targets = [p for p in reversed(self.procs) if names is None or p.name in names]
        for p in targets:
            if p.alive():
                p.signal(signal.SIGINT)
        deadline = time.monotonic() + grace_s
        for p in targets:
            try:
                p.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.signal(signal.SIGKILL)
                try:
                    p.proc.wait(5.0)
                except subprocess.TimeoutExpired:
                    pass
            # children that outlived their leader (same group) go too
            p.signal(signal.SIGKILL)
            p.close_log()
        return {p.name: p.proc.returncode for p in targets}


def package_prefix(package, fallback_install_dir=None):
    """Return the install prefix of package (ament index, else fallback_install_dir/package)."""
    try:
        from ament_index_python.packages import get_package_prefix
        return pathlib.Path(get_package_prefix(package))
    except (ImportError, LookupError, ValueError):
        if fallback_install_dir is None:
            raise FileNotFoundError(f'package {package} is not installed') from None
        return pathlib.Path(fallback_install_dir) / package


def parameter_files(params_file):
    """Return the YAML files a node reads, in order: the robot YAML beside params_file, then it.

    The robot's geometry (ROBOT_YAML, a ``/**`` section) is shared by every node, so a node's
    own file holds only its overrides; later files win, as with repeated ``--params-file``.
    """
    if params_file is None:
        return []
    params_file = pathlib.Path(params_file)
    robot = params_file.parent / ROBOT_YAML
    if params_file.name != ROBOT_YAML and robot.is_file():
        return [robot, params_file]
    return [params_file]


def node_command(prefix, package, executable, params_file=None, params=None, args=()):
    """Return the argv that `ros2 run package executable --ros-args ...` would run.

    params_file is the node's YAML; the robot YAML beside it is passed first
    (``parameter_files``). params (``-p``) come last and win over both.
    """
    path = pathlib.Path(prefix) / 'lib' / package / executable
    if not path.exists():
        raise FileNotFoundError(f'{path} is not installed: run `make setup` first')
    cmd = [sys.executable, str(path), *args, '--ros-args']
    for yaml_path in parameter_files(params_file):
        cmd += ['--params-file', str(yaml_path)]
    for key, value in (params or {}).items():
        cmd += ['-p', f'{key}:={ros_value(value)}']
    return cmd


def ros_value(value):
    """Format a parameter value for `-p name:=value` (YAML syntax, uniform list types)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        if any(isinstance(v, float) for v in value):
            value = [float(v) for v in value]
        return '[' + ','.join(ros_value(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(value) if value != int(value) or abs(value) >= 1e15 else f'{value:.1f}'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'" if value == '' or ':' in value else value
    return str(value)


def _dds_port_free(domain):
    """Return True if no DDS participant of domain holds its first unicast port here."""
    port = 7410 + 250 * domain
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(('0.0.0.0', port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return False
            raise
    return True


class DomainLease:
    """A ROS domain id nobody else on this machine uses, held until release()."""

    def __init__(self, domain=None, lock_dir='/tmp'):
        candidates = [domain] if domain is not None else random.sample(DOMAIN_RANGE,
                                                                       len(DOMAIN_RANGE))
        for d in candidates:
            lock = open(pathlib.Path(lock_dir) / f'aslam-demo-domain-{d}.lock', 'w')
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                lock.close()
                continue
            if domain is not None or _dds_port_free(d):
                self.domain, self._lock = d, lock
                return
            lock.close()
        raise RuntimeError('no free ROS domain id in 1..99 on this machine')

    def release(self):
        if self._lock is not None:
            self._lock.close()
            self._lock = None


def free_tcp_port(host='127.0.0.1', preferred=None):
    """Return a TCP port free on host now (preferred first if given)."""
    for port in ([preferred] if preferred else []) + [0]:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((host, port))
            except OSError:
                continue
            return s.getsockname()[1]
    raise RuntimeError(f'no free TCP port on {host}')


def ensure_key_file(path):
    """Create a 32-byte random link key at path (mode 0600) unless one exists; return path."""
    path = pathlib.Path(path).expanduser()
    if path.exists():
        if path.stat().st_size < 16:
            raise ValueError(f'key file {path} holds fewer than 16 bytes')
        mode = stat.S_IMODE(path.stat().st_mode)
        if mode not in (0o600, 0o400):      # the base_driver and the sim refuse it too
            raise ValueError(f'key file {path} has mode {mode:04o}; a link key must be 0600 '
                             f'or 0400 (run: chmod 600 {path})')
        return path
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'wb') as f:
        f.write(secrets.token_bytes(KEY_BYTES))
    return path
