"""Demo process management without ROS: groups stop cleanly, leases, ports, the key file."""

import os
import signal
import socket
import stat
import subprocess
import sys
import time

import pytest

from aslam_bringup import processes
from aslam_testing import executable


def _pids_alive(pids):
    alive = []
    for pid in pids:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        alive.append(pid)
    return alive


def test_stop_interrupts_then_kills_a_stubborn_group_with_its_children(tmp_path):
    group = processes.ProcessGroup(tmp_path / 'logs', dict(os.environ))
    polite = group.start('polite', [sys.executable, '-c', 'import time; time.sleep(60)'])
    # ignores SIGINT and leaves a grandchild in its process group
    script = ('import signal, subprocess, sys, time; signal.signal(signal.SIGINT, signal.SIG_IGN);'
              'c = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]);'
              'print(c.pid, flush=True); time.sleep(60)')
    stubborn = group.start('stubborn', [sys.executable, '-c', script])
    deadline = time.monotonic() + 10
    while not stubborn.tail().strip() and time.monotonic() < deadline:
        time.sleep(0.05)
    grandchild = int(stubborn.tail().split()[0])
    t0 = time.monotonic()
    codes = group.stop(grace_s=1.0)
    assert time.monotonic() - t0 < 8.0
    assert codes['polite'] != 0 and codes['stubborn'] == -signal.SIGKILL
    assert not polite.alive() and not stubborn.alive()
    deadline = time.monotonic() + 5
    while _pids_alive([grandchild]) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _pids_alive([grandchild]), 'the grandchild outlived the demo'
    assert list(codes) == ['stubborn', 'polite']            # newest first
    assert (tmp_path / 'logs' / 'stubborn.log').is_file()


def test_dead_lists_processes_that_exited(tmp_path):
    group = processes.ProcessGroup(tmp_path, dict(os.environ))
    group.start('quick', [sys.executable, '-c', 'print("bye")'])
    group.start('slow', [sys.executable, '-c', 'import time; time.sleep(30)'])
    deadline = time.monotonic() + 10
    while not group.dead() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert [p.name for p in group.dead()] == ['quick']
    assert group.dead()[0].tail() == 'bye'
    group.stop(grace_s=2.0)


def test_domain_leases_are_exclusive(tmp_path):
    a = processes.DomainLease(lock_dir=tmp_path)
    b = processes.DomainLease(lock_dir=tmp_path)
    assert a.domain != b.domain and 1 <= a.domain <= 99
    with pytest.raises(RuntimeError):
        processes.DomainLease(a.domain, lock_dir=tmp_path)
    a.release()
    again = processes.DomainLease(a.domain, lock_dir=tmp_path)
    assert again.domain == a.domain
    again.release()
    b.release()


def test_a_domain_whose_dds_port_is_taken_is_not_free():
    for domain in range(60, 99):
        if processes._dds_port_free(domain):
            break
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('0.0.0.0', 7410 + 250 * domain))
        assert not processes._dds_port_free(domain)
    assert processes._dds_port_free(domain)


def test_free_tcp_port_can_be_bound():
    port = processes.free_tcp_port()
    with socket.socket() as s:
        s.bind(('127.0.0.1', port))
    with socket.socket() as held:
        held.bind(('127.0.0.1', 0))
        taken = held.getsockname()[1]
        assert processes.free_tcp_port(preferred=taken) != taken


def test_key_file_is_created_once_private_and_random(tmp_path):
    path = processes.ensure_key_file(tmp_path / 'cfg' / 'lora.key')
    key = path.read_bytes()
    assert len(key) == 32 and len(set(key)) > 8
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert processes.ensure_key_file(path).read_bytes() == key
    short = tmp_path / 'short.key'
    short.write_bytes(b'x' * 8)
    with pytest.raises(ValueError, match='16 bytes'):
        processes.ensure_key_file(short)
    path.chmod(0o644)
    with pytest.raises(ValueError, match=f'chmod 600 {path}'):
        processes.ensure_key_file(path)


@pytest.mark.parametrize('value, text', [
    (True, 'true'), (3, '3'), (2.0, '2.0'), (0.25, '0.25'), ([0, 1.5, 2], '[0.0,1.5,2.0]'),
    ([1, 2], '[1,2]'), ('paper', 'paper'), ('', "''"), ('socket://h:1', "'socket://h:1'")])
def test_parameter_values_are_formatted_for_ros_args(value, text):
    assert processes.ros_value(value) == text


def test_node_command_runs_the_installed_script(tmp_path):
    exe = tmp_path / 'lib' / 'pkg' / 'tool'
    exe.parent.mkdir(parents=True)
    exe.write_text('')
    cmd = processes.node_command(tmp_path, 'pkg', 'tool', tmp_path / 'p.yaml', {'a': 1},
                                 args=['-o', 'x'])
    assert cmd == [sys.executable, str(exe), '-o', 'x', '--ros-args', '--params-file',
                   str(tmp_path / 'p.yaml'), '-p', 'a:=1']
    with pytest.raises(FileNotFoundError):
        processes.node_command(tmp_path, 'pkg', 'missing')


def test_node_command_passes_the_robot_yaml_before_the_nodes_own(tmp_path):
    exe = tmp_path / 'lib' / 'pkg' / 'tool'
    exe.parent.mkdir(parents=True)
    exe.write_text('')
    (tmp_path / 'robot.yaml').write_text('/**:\n  ros__parameters: {robot_radius_m: 0.3}\n')
    cmd = processes.node_command(tmp_path, 'pkg', 'tool', tmp_path / 'p.yaml', {'a': 1})
    assert cmd[cmd.index('--ros-args'):] == [
        '--ros-args', '--params-file', str(tmp_path / 'robot.yaml'),
        '--params-file', str(tmp_path / 'p.yaml'), '-p', 'a:=1']
    assert processes.parameter_files(tmp_path / 'robot.yaml') == [tmp_path / 'robot.yaml']
    assert processes.parameter_files(None) == []


def test_the_demo_refuses_a_key_readable_by_others_before_starting(tmp_path):
    key = tmp_path / 'lora.key'
    key.write_bytes(bytes(range(32)))
    key.chmod(0o644)
    proc = subprocess.run([sys.executable, str(executable('aslam_bringup', 'demo')),
                           '--world', 'small_rooms', '--key-file', str(key),
                           '--out', str(tmp_path / 'o')],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip().count('\n') == 0 and f'chmod 600 {key}' in proc.stderr
