"""The worker: one job at a time; clicks during a job are refused, settings are queued."""

import threading

from vlmnav_app.web.worker import Worker


def test_refuses_while_busy_and_queues_on_request():
    events = []
    worker = Worker(on_busy=lambda busy: events.append(busy))
    release = threading.Event()
    order = []
    first = worker.try_submit(lambda: (release.wait(10), order.append("first")))
    assert first is not None and worker.busy
    assert worker.try_submit(lambda: order.append("refused")) is None
    queued = worker.try_submit(lambda: order.append("queued"), queue=True)
    assert queued is not None
    release.set()
    first.result(10)
    queued.result(10)
    assert order == ["first", "queued"] and not worker.busy
    assert events[0] is True and events[-1] is False
    assert events.count(False) == 1, "buttons are re-enabled once, when the queue is empty"
    worker.shutdown()


def test_a_failing_job_frees_the_worker():
    worker = Worker()
    future = worker.try_submit(lambda: 1 / 0)
    try:
        future.result(10)
    except ZeroDivisionError:
        pass
    assert not worker.busy and worker.try_submit(lambda: 42).result(10) == 42
    worker.shutdown()
