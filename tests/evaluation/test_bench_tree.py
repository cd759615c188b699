"""The in-flight benchmark's memory and CPU sampler finds the whole process tree of the eval (its
workers, and theirs) from the threads' `children` files, the same processes a scan of every
process's parent finds, and sums their memory."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from vlmnav_app.bench.inflight import _tree, _tree_by_scan, tree_usage

# A parent that starts a child from a second thread, and a grandchild through a shell.
TREE = """
import subprocess, threading, time
threading.Thread(target=lambda: subprocess.Popen(["sleep", "20"])).start()
subprocess.Popen(["sh", "-c", "sleep 20 & sleep 20"])
time.sleep(20)
"""


@pytest.fixture
def process_tree():
    parent = subprocess.Popen([sys.executable, "-c", TREE])
    try:
        deadline = time.monotonic() + 20
        while len(_tree_by_scan(parent.pid)) < 5 and time.monotonic() < deadline:
            time.sleep(0.05)
        yield parent.pid
    finally:
        for pid in _tree_by_scan(parent.pid)[1:]:
            subprocess.run(["kill", str(pid)], check=False)
        parent.kill()
        parent.wait()


def test_the_tree_from_children_files_is_the_tree_from_a_scan(process_tree):
    scanned = sorted(_tree_by_scan(process_tree))
    assert len(scanned) == 5  # parent, sleep, sh, and the shell's two sleeps
    assert sorted(_tree(process_tree)) == scanned


def test_tree_usage_sums_every_process_of_the_tree(process_tree):
    rss, cpu = tree_usage(process_tree)
    page_rss = 0
    for pid in _tree_by_scan(process_tree):
        with open(f"/proc/{pid}/statm") as statm:
            page_rss += int(statm.read().split()[1])
    assert abs(rss - page_rss * os.sysconf("SC_PAGE_SIZE")) < 8 * 2**20  # the same processes (pages move a little)
    assert rss > 5 * 2**20 and cpu >= 0.0
