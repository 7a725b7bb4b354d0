"""The node runner's Worker: order, bounded inbox with counted drops, errors, stop."""

import threading

from aslam_common.ros.runner import Worker


def test_items_are_handled_in_order():
    seen = []
    worker = Worker(seen.append, depth=100)
    for i in range(50):
        worker.submit(i)
    assert worker.wait_idle(5.0)
    worker.stop()
    assert seen == list(range(50)) and worker.dropped == 0 and worker.processed == 50


def test_a_full_inbox_drops_the_oldest_and_counts_it():
    gate, started = threading.Event(), threading.Event()
    seen = []

    def handle(item):
        started.set()
        gate.wait(5.0)
        seen.append(item)

    worker = Worker(handle, depth=2)
    worker.submit(0)                      # taken by the thread, blocked on the gate
    assert started.wait(5.0)
    assert worker.submit(1) and worker.submit(2)
    assert not worker.submit(3)           # 1 dropped
    gate.set()
    assert worker.wait_idle(5.0)
    worker.stop()
    assert seen == [0, 2, 3] and worker.dropped == 1


def test_a_failing_item_is_reported_and_the_worker_goes_on():
    errors = []

    def handle(item):
        if item == 1:
            raise ValueError('bad item')

    worker = Worker(handle, depth=5, on_error=errors.append)
    for i in range(3):
        worker.submit(i)
    assert worker.wait_idle(5.0)
    worker.stop()
    assert [str(e) for e in errors] == ['bad item'] and worker.processed == 3
