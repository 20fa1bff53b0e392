"""Interrupting commands that run worker processes: prompt, one line, status 130 / 143, no worker left
behind (also when the parent is killed outright)."""
import os
import signal
import time

import pytest
from helpers import alive
from test_cli_traps import LF, _start

from rmfac.cli.workers import open_executor, process_pool, stop_pool


def _children(pid):
    """The pids of the direct children of ``pid`` (from /proc)."""
    out = []
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                with open(f"/proc/{name}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(name))
    return out


def _wait_gone(pids, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end and any(alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def _sleep(s):
    time.sleep(s)
    return s


def test_stop_pool_terminates_running_workers_at_once():
    ex = process_pool(2)
    futures = [ex.submit(_sleep, 30) for _ in range(4)]
    time.sleep(2.0)                                 # the workers are up and busy
    pids = list(ex._processes)                      # the pool's workers (not the resource tracker)
    assert len(pids) == 2 and set(pids) <= set(_children(os.getpid()))
    stop_pool(ex, wait=False)
    assert _wait_gone(pids, 30) == []               # terminated, not waited for (the tasks sleep 30 s)
    # the queued tasks end too: cancelled, or failed as the pool's manager thread sees its workers gone
    # (asynchronously, so waited for; the tasks themselves would sleep 30 s)
    end = time.monotonic() + 20
    while time.monotonic() < end and not all(f.done() for f in futures):   # done() includes cancelled
        time.sleep(0.05)
    assert all(f.cancelled() or f.exception() is not None for f in futures)


def _sweep(tmp_path):
    """A sweep on 2 workers long enough to be caught mid-run (8,000 runs of 1500 steps)."""
    out = tmp_path / "sw.csv"
    args = ["sweep", LF, "--grid", "eta=0.02:0.3:800", "--steps", "1500", "--seeds", "10", "--workers", "2",
            "--out", str(out)]
    return _start(args, tmp_path, marker="sweep")


def _workers_of(proc, timeout=240):
    """The pool's worker processes of ``proc`` (spawned: their command line runs spawn_main), once both
    are up; fails if the command ends first."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, "the sweep ended before its workers were seen"
        found = []
        for pid in _children(proc.pid):
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as fh:
                    if b"spawn_main" in fh.read():
                        found.append(pid)
            except OSError:
                pass
        if len(found) >= 2:
            return found
        time.sleep(0.05)
    raise AssertionError("no worker processes")


@pytest.mark.slow
@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_sweep_with_workers_stops_cleanly(tmp_path, sig, status):
    proc, lines, seen = _sweep(tmp_path)
    assert seen.wait(240), "the sweep did not start"
    workers = _workers_of(proc)
    time.sleep(1.0)                                 # workers computing
    proc.send_signal(sig)
    rc = proc.wait(60)               # how fast: benchmarks/bench_interrupt.py (no timed assertions here)
    text = "".join(lines)
    assert rc == status, text
    assert "Traceback" not in text and text.strip().splitlines()[-1].strip().startswith("rmfac: interrupted")
    assert sum("rmfac: interrupted" in line or "chunks are saved" in line for line in text.splitlines()) == 1
    assert _wait_gone(workers, 30) == []
    assert not [f for f in os.listdir(tmp_path) if f.endswith((".csv", ".json"))]


@pytest.mark.slow
def test_workers_die_with_a_killed_parent(tmp_path):
    proc, lines, seen = _sweep(tmp_path)
    assert seen.wait(240), "the sweep did not start"
    workers = _workers_of(proc)
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert _wait_gone(workers, 30) == []


def test_open_executor_without_a_scheduler():
    from concurrent.futures import ProcessPoolExecutor

    assert open_executor(0) == (None, None)
    ex, bad = open_executor(2)
    try:
        assert bad is None and isinstance(ex, ProcessPoolExecutor) and ex._max_workers == 2
        assert ex._mp_context.get_start_method() == "spawn"
    finally:
        stop_pool(ex)
    assert open_executor(-1) == (None, "--workers -1: expected a number >= 0")
    assert open_executor(1, "tcp://h:1") == (None, "--scheduler tcp://h:1 and --workers 1: give one of the two (a dask "
                                                  "cluster or processes here)")
    for address in ("tcp://", "tcp://:8786", "tcp://a b:1"):
        assert open_executor(0, address) == (None, f"--scheduler {address}: expected a dask scheduler's address, "
                                                   f"tcp://HOST:PORT")
