"""How `eval --workers` starts its worker processes and ends them: forked, with what the runner
has imported, from a process where a fork is safe (one thread, no GL context, Linux), spawned
otherwise (each case in a fresh interpreter: the test process itself has threads and GL
contexts); ended, whatever they do with SIGTERM."""

import json
import subprocess
import sys

import pytest

from tests.conftest import REPO

# Runs in a fresh interpreter; prints one JSON object. A worker's answer to `probe` says whether
# it has this process's module globals (`MARK`, set here after the import: only a fork copies
# it) and the run's imports (the SDK here: imported before the fork, or by the initializer).
SCRIPT = r"""
import json, os, sys, threading
from vlmnav_app.evaluation import runner

runner.MARK = os.getpid()
probe = "(getattr(__import__('vlmnav_app.evaluation.runner').evaluation.runner, 'MARK', None), 'google.genai' in __import__('sys').modules)"

def workers_answer():
    pool = runner._start_pool(2, (*runner.WARM_IMPORTS, "google.genai"))
    try:
        answers = [pool.executor.submit(eval, probe).result(timeout=120) for _ in range(2)]
        return pool.start_method, answers
    finally:
        pool.terminate()

report = {"plain": runner._start_method()}
report["plain_pool"] = workers_answer()
stop = threading.Event()
other = threading.Thread(target=stop.wait)
other.start()
report["with_a_thread"] = runner._start_method()
stop.set()
other.join()
from vlmnav_app.sim.render_gl import shared_context
shared_context()
report["after_gl"] = runner._start_method()
report["after_gl_pool"] = workers_answer()
print(json.dumps(report))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a fork is used on Linux only")
def test_workers_are_forked_with_the_runs_imports_only_where_a_fork_is_safe():
    result = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    method, answers = report["plain_pool"]
    assert report["plain"] == "fork" and method == "fork"
    for mark, has_sdk in answers:  # this process's globals and its imports, copied
        assert mark is not None and has_sdk
    assert report["with_a_thread"] == "spawn"  # a lock another thread holds would stay held
    assert report["after_gl"] == "spawn"  # an EGL display does not survive a fork
    method, answers = report["after_gl_pool"]
    assert method == "spawn"
    for mark, has_sdk in answers:  # a fresh interpreter, which imported the run's modules itself
        assert mark is None and has_sdk


def test_ending_the_pool_ends_a_worker_that_does_not_act_on_sigterm():
    """`_Pool.terminate` (Ctrl-C, a refused run) leaves no worker behind, even a busy one that
    ignores SIGTERM: it is killed; and once it returns no worker reads as alive (the pool's
    manager thread reaps them too, and a worker it reaped read as alive to a racing check)."""
    import multiprocessing
    import signal
    import time

    from vlmnav_app.evaluation import runner

    pool = runner._start_pool(1)
    try:
        (process,) = list(pool.executor._processes.values())
        pool.executor.submit(signal.signal, signal.SIGTERM, signal.SIG_IGN).result(timeout=120)
        pool.executor.submit(time.sleep, 120)
        time.sleep(1)  # the worker has taken the sleep
    finally:
        pool.terminate()
    assert not process.is_alive()
    assert process not in multiprocessing.active_children()
