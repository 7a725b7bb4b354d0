"""Run the same jobs as Ray tasks, on a local Ray instance or a Ray cluster.

Ray is optional (``pip install ray``, the package's ``ray`` extra); ``available()`` says
whether it can be imported. Each task runs worker.execute in a Ray worker process (one CPU
each, no retries), so a run that kills its worker becomes a CRASHED row. At most as many tasks
as the cluster has CPUs are in flight, so a task's time since submission is close to its run
time: one past the job timeout is cancelled (force: its worker is killed) and is a TIMEOUT
row. Every node of a cluster needs this workspace (aslam_eval and what it imports) on its
Python path, and the run directories on a file system the driver sees.
"""

import time

from aslam_eval.sweeps import worker

POLL_S = 1.0
RAYLET_WAIT_S = 120


def available():
    """Return True when ray can be imported."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def connect(address, num_cpus=None):
    """Start (address 'auto': ray.init(), local) or join (ray.init(address=...)) Ray.

    Return True when this call started it, False when Ray was already initialised in this
    process (then that instance is used as it is, and left running).
    """
    import os

    import ray
    if ray.is_initialized():
        return False
    # a loaded machine can take longer than Ray's default 10 s to register its raylet
    os.environ.setdefault('RAY_raylet_start_wait_time_s', str(RAYLET_WAIT_S))
    kwargs = {'log_to_driver': False, 'include_dashboard': False}
    if address == 'auto':
        if num_cpus:
            kwargs['num_cpus'] = int(num_cpus)
        ray.init(**kwargs)
    else:
        ray.init(address=address, **kwargs)
    return True


def _task(job, runner):
    return worker.execute(job, runner)


def run(jobs, on_result, timeout_s=None, runner=None, address='auto', num_cpus=None,
        shutdown=True):
    """Run every Job as a Ray task; call on_result(job, outcome) here as each one ends.

    Connects first unless Ray is initialised already; shuts down at the end (shutdown) only
    the instance it started. Ctrl-C cancels what is in flight and re-raises
    KeyboardInterrupt.
    """
    import ray
    started = connect(address, num_cpus)
    shutdown = shutdown and started
    runner = runner or worker.default_runner()
    remote = ray.remote(num_cpus=1, max_retries=0)(_task)
    slots = max(1, int(ray.cluster_resources().get('CPU', 1)))
    pending = list(jobs)[::-1]
    flying = {}                               # ObjectRef -> (job, submitted)
    try:
        while pending or flying:
            while pending and len(flying) < slots:
                job = pending.pop()
                job.run_dir.mkdir(parents=True, exist_ok=True)
                flying[remote.remote(job.job, runner)] = (job, time.monotonic())
            ready, _ = ray.wait(list(flying), num_returns=1, timeout=POLL_S)
            now = time.monotonic()
            for ref in ready:
                job, t0 = flying.pop(ref)
                on_result(job, _outcome(ray, ref, job, now - t0))
            if timeout_s:
                for ref, (job, t0) in list(flying.items()):
                    if now - t0 > timeout_s:
                        ray.cancel(ref, force=True)
                        flying.pop(ref)
                        on_result(job, {'status': worker.TIMEOUT, 'report': None,
                                        'wall_s': now - t0,
                                        'message': f'cancelled after the {timeout_s:g} s '
                                                   f'job timeout'})
    except KeyboardInterrupt:
        for ref in flying:
            ray.cancel(ref, force=True)
        raise
    finally:
        if shutdown:
            ray.shutdown()


def _outcome(ray, ref, job, wall_s):
    """Return the task's outcome; a task whose worker died is a CRASHED row."""
    try:
        return ray.get(ref)
    except Exception as exc:  # noqa: BLE001 (RayTaskError, WorkerCrashedError, ...)
        return {'status': worker.CRASHED, 'report': None, 'wall_s': wall_s,
                'message': f'ray: {worker.error_line(exc)}'}
