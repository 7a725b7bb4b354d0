"""Run a node the same way everywhere: one SingleThreadedExecutor, heavy work in Workers.

Why not rclpy's MultiThreadedExecutor: on a loaded 2-core machine it was seen to leave a
subscription uncalled for up to 1 s while other callbacks ran (ros2/rclpy issues 1452, 1223),
and a sensor-data queue of depth 5 then drops scans. Here every executor callback is short
(take a message, queue it, answer a service); work that can take long (registering a scan,
rebuilding a grid) runs on a :class:`Worker` thread with a bounded inbox whose drops are
counted. The executor keeps taking /odom off the wire and publishing /tf at its rate while a
worker computes.
"""

from collections import deque
import signal
import sys
import threading

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from aslam_common.params import ParameterError


class Worker:
    """A thread that hands queued items to handler(item), oldest first, one at a time.

    The inbox holds at most ``depth`` items; submitting to a full inbox drops the oldest
    (as a KEEP_LAST queue does) and counts it in ``dropped``. ``handler`` exceptions are
    passed to ``on_error(exc)`` so one bad item never ends the thread.
    """

    def __init__(self, handler, depth=5, name='worker', on_error=None):
        self._handler = handler
        self._on_error = on_error
        self._inbox = deque()
        self._depth = int(depth)
        self._cv = threading.Condition()
        self._stop = False
        self._busy = False
        self.dropped = 0
        self.processed = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, item):
        """Queue item; return False when the inbox was full and its oldest item was dropped."""
        with self._cv:
            full = len(self._inbox) >= self._depth
            if full:
                self._inbox.popleft()
                self.dropped += 1
            self._inbox.append(item)
            self._cv.notify()
        return not full

    def pending(self):
        """Return how many items wait, plus the one being handled."""
        with self._cv:
            return len(self._inbox) + (1 if self._busy else 0)

    def wait_idle(self, timeout=None):
        """Block until the inbox is empty and nothing is being handled; return True if so."""
        with self._cv:
            return self._cv.wait_for(lambda: not self._inbox and not self._busy, timeout)

    def _run(self):
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._inbox or self._stop)
                if self._stop and not self._inbox:
                    return
                item = self._inbox.popleft()
                self._busy = True
            try:
                self._handler(item)
            except Exception as exc:  # noqa: BLE001 - one bad item must not end the worker
                if self._on_error is None:
                    raise
                self._on_error(exc)
            finally:
                with self._cv:
                    self._busy = False
                    self.processed += 1
                    self._cv.notify_all()

    def stop(self, timeout=5.0, drain=False):
        """Stop the thread (after the queued items when drain) and wait for it."""
        with self._cv:
            if not drain:
                self._inbox.clear()
            self._stop = True
            self._cv.notify_all()
        self._thread.join(timeout)


class StopSignals:
    """SIGINT/SIGTERM noted, never raised: the spin loop of :func:`run` ends at the next turn.

    Raising from a handler (KeyboardInterrupt) lands wherever Python runs, which may be
    inside a callback half done (a base goal accepted but its handle not yet kept, so it
    can never be cancelled) or inside rclpy's C++, where pybind11 replaces it with a
    TypeError. A node that needs a live context on the way out (to send an action result)
    calls :meth:`install` instead of keeping rclpy's handler, which shuts the context down.
    """

    signum = None

    @classmethod
    def install(cls):
        cls.signum = None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, cls._note)

    @classmethod
    def _note(cls, signum, _frame):
        cls.signum = signum


def run(node_factory, name, args=None):
    """Init rclpy, build the node, spin it until Ctrl-C or shutdown; return the exit code.

    A bad parameter (ParameterError, or rclpy's own ParameterException) is one line on the
    log and exit code 2, no traceback. On the way out the node's ``shutdown()`` runs when it
    has one (stop workers, stop the base), then the node is destroyed.
    """
    rclpy.init(args=args)
    logger = rclpy.logging.get_logger(name)
    try:
        node = node_factory()
    except (ParameterError, ParameterException) as exc:
        logger.fatal(f'invalid configuration: {exc}')
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and StopSignals.signum is None:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # a take racing SIGINT's shutdown (rclpy): a clean stop
        if rclpy.ok():
            raise
    finally:
        shutdown = getattr(node, 'shutdown', None)
        if shutdown is not None:
            try:
                shutdown()
            except Exception as exc:  # noqa: BLE001 - the node still has to be destroyed
                logger.error(f'shutdown failed: {exc!r}')
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_for(node_factory, name):
    """Return a console-script main() that runs node_factory and exits with its code."""
    def main(args=None):
        sys.exit(run(node_factory, name, args))
    main.__doc__ = f'Run the {name} node (ros2 run entry point).'
    return main
