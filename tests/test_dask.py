"""Work on other processes: futures of every executor collected in completion order (dask's own
``as_completed`` for dask futures), the pre-flight pickling check (one clear error naming the part,
before any submission or file), ``--scheduler`` on the command line, and a real dask LocalCluster
(127.0.0.1 only) whose worker process is killed mid-run: nothing lost, progress and the checkpoint
advance while the lost task is recomputed, the sweep equal byte for byte to the one-process sweep."""
import json
import os
import signal
import threading
import time
import uuid
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
from helpers import alive

import rmfac
from rmfac.checkpoint import Checkpoint, as_completed, check_sendable, run_chunks, unpicklable_part
from rmfac.cli.commands import main
from rmfac.errors import UnpicklableError

LF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples", "scenarios", "leader_follower.toml")

#: generous: the machine may be loaded (2 cores shared); nothing here is timed
WAIT = 240


def _cluster(n_workers=2):
    distributed = pytest.importorskip("distributed")
    return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                    dashboard_address="127.0.0.1:0", silence_logs=50)


@pytest.fixture(scope="module")
def cluster():
    with _cluster() as cl:
        yield cl


@pytest.fixture
def client(cluster):
    import distributed

    with distributed.Client(cluster, set_as_default=False) as c:
        yield c


def _small_file(tmp_path, steps=120):
    f = tmp_path / "lf.toml"
    f.write_text(open(LF).read().replace("steps = 1500", f"steps = {steps}"))
    return str(f)


def _with_lambda_disturbance(sc):
    """``sc`` with a disturbance given as a lambda (fine in this process, not picklable)."""
    return rmfac.Scenario(steps=sc.steps, graph=sc.graph, plant=sc.plant, controller=sc.controller, leader=sc.leader,
                          initial_output=sc.initial_output, disturbance=lambda k: 0.01 * np.sin(0.1 * k))


# ------------------------------------------------------------------ as_completed


def _wait_event(name, timeout):
    import distributed

    return distributed.Event(name).wait(timeout)


def test_dask_futures_come_in_completion_order(client):
    import distributed

    name = f"go-{uuid.uuid4().hex}"
    slow = client.submit(_wait_event, name, WAIT, pure=False)     # waits until the test has seen the other
    fast = client.submit(abs, -3, pure=False)
    it = iter(as_completed([slow, fast]))
    first = next(it)
    distributed.Event(name, client=client).set()
    second = next(it)
    assert first is fast and second is slow
    assert fast.result() == 3 and slow.result() is True          # the slow one saw the event, not its timeout


class _Later:
    """A future of another kind: ``done()`` and ``result()`` only."""

    def __init__(self, value):
        self.value, self.ready = value, threading.Event()

    def done(self):
        return self.ready.is_set()

    def result(self):
        assert self.ready.is_set()
        return self.value


def test_other_futures_are_polled_in_completion_order():
    a, b = _Later("a"), _Later("b")
    b.ready.set()
    timer = threading.Timer(0.3, a.ready.set)
    timer.start()
    try:
        assert [f.result() for f in as_completed([a, b], poll=0.01)] == ["b", "a"]
    finally:
        timer.cancel()


def test_objects_with_result_only_come_in_the_order_given():
    class Plain:
        def __init__(self, v):
            self.v = v

        def result(self):
            return self.v

    assert [f.result() for f in as_completed([Plain(2), Plain(1)])] == [2, 1]


# ------------------------------------------------------------------ pre-flight pickling


def test_unpicklable_part_names_the_innermost_part():
    lock = threading.Lock()
    path, part, error = unpicklable_part({"a": [1, {"b": 2.0, "lock": lock}], "c": "x"}, "payload")
    assert path == "payload['a'][1]['lock']" and part is lock and isinstance(error, TypeError)
    assert unpicklable_part({"a": [1, (2.0, "x")]}, "payload") is None


def test_sweep_refuses_an_unpicklable_scenario_before_anything(tmp_path):
    from rmfac.analysis.sweeps import sweep

    sc = _with_lambda_disturbance(rmfac.paper_scenario("leader-follower", steps=60))
    cp = tmp_path / "sw.csv.checkpoint"
    with ProcessPoolExecutor(1) as ex:
        with pytest.raises(UnpicklableError) as e:
            sweep(sc, {"eta": [0.1, 0.2]}, executor=ex, checkpoint=cp)
        assert not ex._processes                      # no worker was started: nothing was submitted
    msg = str(e.value)
    assert msg.startswith("scenario.disturbance.fn (in the FunctionDisturbance at scenario.disturbance): the "
                          "function <lambda> (_with_lambda_disturbance.<locals>.<lambda>) cannot be sent to another "
                          "process ("), msg
    assert msg.endswith("): define it at module level in an importable module, or run without workers")
    assert not cp.exists() and os.listdir(tmp_path) == []        # nothing written


def test_threads_need_no_pickling():
    from rmfac.analysis.sweeps import sweep

    sc = _with_lambda_disturbance(rmfac.paper_scenario("leader-follower", steps=60))
    with ThreadPoolExecutor(2) as ex:
        a = sweep(sc, {"eta": [0.1, 0.2]}, executor=ex, points_per_task=1)
    assert a.csv_text() == sweep(sc, {"eta": [0.1, 0.2]}).csv_text()


def test_attack_study_refuses_an_unpicklable_scenario_before_anything(tmp_path):
    from rmfac.analysis.attack import AttackBudget
    from rmfac.analysis.attack.study import StudySettings, run_study

    sc = _with_lambda_disturbance(rmfac.paper_scenario("leader-follower", steps=60, attacks="none"))
    cp = tmp_path / "study.checkpoint"
    with ProcessPoolExecutor(1) as ex:
        with pytest.raises(UnpicklableError, match=r"^scenario\.disturbance\.fn .*<lambda>"):
            run_study(sc, AttackBudget(fdi_amplitude=0.1), StudySettings(evaluations=4, optimizer="random"),
                      executor=ex, checkpoint=cp)
        assert not ex._processes
    assert not cp.exists()


def test_run_chunks_checks_before_making_the_checkpoint(tmp_path):
    made = []

    def checkpoint():
        made.append(1)
        return Checkpoint(tmp_path / "c", "demo", {}, chunks=2)

    f = lambda x: {"x": np.zeros(1)}  # noqa: E731
    with ProcessPoolExecutor(1) as ex:
        with pytest.raises(UnpicklableError, match=r"^the task function: the function <lambda>"):
            run_chunks([1, 1], lambda j: (f, (j,)), checkpoint=checkpoint, executor=ex)
    assert made == [] and not (tmp_path / "c").exists()


def test_dask_sends_what_cloudpickle_can(client):
    """The dask client's pickler (cloudpickle) sends a lambda by value: the same check lets it through."""
    from rmfac.analysis.sweeps import sweep

    sc = _with_lambda_disturbance(rmfac.paper_scenario("leader-follower", steps=60))
    check_sendable(client, sweep, (sc,))
    grid = {"eta": [0.1, 0.2, 0.3]}
    assert sweep(sc, grid, executor=client, points_per_task=1).csv_text() == sweep(sc, grid).csv_text()


# ------------------------------------------------------------------ a worker killed mid-run


def _chunk(j, marker):
    """Chunk ``j``; the first attempt at chunk 0 writes its pid to ``marker`` and waits to be killed."""
    if j == 0 and not os.path.exists(marker):
        with open(marker + ".tmp", "w") as fh:
            fh.write(str(os.getpid()))
        os.replace(marker + ".tmp", marker)
        time.sleep(WAIT * 3)                      # killed by the test long before
    return {"x": np.full(1, float(j))}


class _Recorder:
    """The progress callback: records (done, chunk files in the checkpoint, chunk 0 saved)."""

    def __init__(self, folder):
        self.folder, self.calls, self.first = folder, [], threading.Event()

    def files(self):
        return sorted(f for f in os.listdir(self.folder) if f.startswith("chunk-")) if os.path.isdir(self.folder) \
            else []

    def __call__(self, done, total):
        files = self.files()
        self.calls.append((done, total, len(files), "chunk-000000.npz" in files))
        if done > 0:
            self.first.set()


def _killer(pid_of, when, killed):
    """A thread that kills the worker process ``pid_of()`` once ``when`` is set (or after WAIT s)."""
    def run():
        when.wait(WAIT)
        end = time.monotonic() + WAIT
        pid = pid_of()
        while pid is None and time.monotonic() < end:
            time.sleep(0.05)
            pid = pid_of()
        if pid is not None:
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def test_a_lost_task_holds_back_only_itself(tmp_path):
    """Chunk 0 is lost with its worker (SIGKILL) while the others complete on the other worker: they are
    shown and saved before chunk 0 is recomputed; every chunk arrives, with its own numbers."""
    import distributed

    marker = str(tmp_path / "pid")
    folder = str(tmp_path / "c")
    n = 8
    rec = _Recorder(folder)

    def pid_of():
        return int(open(marker).read()) if os.path.exists(marker) else None

    killed = []
    with _cluster() as cl, distributed.Client(cl, set_as_default=False) as client:
        t = _killer(pid_of, rec.first, killed)
        out = run_chunks([1] * n, lambda j: (_chunk, (j, marker)), checkpoint=Checkpoint(folder, "demo", {}, n),
                         progress=rec, executor=client)
        t.join(WAIT)
    assert [o["x"].tolist() for o in out] == [[float(j)] for j in range(n)]         # nothing lost
    assert len(killed) == 1 and not alive(killed[0])                               # a real kill
    done = [c[0] for c in rec.calls]
    assert done == sorted(done) and done[0] == 0 and done[-1] == n and len(done) == n + 1    # monotone, each once
    assert all(files == d for d, _, files, _ in rec.calls)                          # the checkpoint keeps pace
    # the point: chunks after the lost one were shown and saved while it was still to be recomputed
    before = [d for d, _, _, c0 in rec.calls if d > 0 and not c0]
    assert before, rec.calls
    assert sorted(Checkpoint(folder, "demo", {}, n, resume=True).done()) == list(range(n))


def test_python_built_closed_loop_and_scenario_round_trip_through_a_cluster(client):
    """A closed loop and a SystemPlant scenario built in Python (no scenario file) run on the cluster's worker
    processes to the same arrays as here: python-control simulates the loop there, and a sweep's chunks run there."""
    import control as ct
    from helpers import system_plant_scenario
    from rmfac.analysis.sweeps import sweep

    from rmfac.sim.network import input_signals

    sc = system_plant_scenario(steps=30)
    loop = rmfac.build_closed_loop(sc)
    t, U = input_signals(sc)
    remote = client.submit(ct.input_output_response, loop, t, U, X0=loop.x0).result(timeout=WAIT)
    here = ct.input_output_response(loop, t, U, X0=loop.x0)
    np.testing.assert_array_equal(np.asarray(remote.outputs), np.asarray(here.outputs))
    assert np.max(np.abs(here.outputs)) > 0
    grid = {"eta": [0.1, 0.2], "rho": [0.1, 0.3]}
    assert sweep(sc, grid, executor=client, points_per_task=1).csv_text() == sweep(sc, grid).csv_text()


def test_sweep_with_a_killed_worker_equals_the_local_sweep(tmp_path):
    """The real thing: rmfac.analysis.sweep on a 2-worker LocalCluster, one worker process killed
    (SIGKILL) after the first chunk completes; the CSV equals the one-process sweep byte for byte."""
    import distributed
    from rmfac.analysis.sweeps import sweep

    sc = rmfac.paper_scenario("leader-follower", steps=400)
    grid = {"eta": list(np.linspace(0.05, 0.3, 16)), "l3": [1.5, 1.9]}
    folder = str(tmp_path / "sw.checkpoint")
    rec = _Recorder(folder)
    killed, pids = [], {}
    with _cluster() as cl, distributed.Client(cl, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=WAIT)
        pids.update(client.run(os.getpid))                    # worker address -> its process
        t = _killer(lambda: sorted(pids.values())[0], rec.first, killed)
        t0 = time.perf_counter()
        sw = sweep(sc, grid, seeds=3, executor=client, points_per_task=2, progress=rec, checkpoint=folder)
        elapsed = time.perf_counter() - t0
        t.join(WAIT)
    local = sweep(sc, grid, seeds=3, points_per_task=2)
    assert sw.csv_text() == local.csv_text()
    assert len(killed) == 1 and not alive(killed[0])
    done = [c[0] for c in rec.calls]
    assert done == sorted(done) and done[-1] == 32 and len(done) == 16 + 1
    assert all(files * 2 == d for d, _, files, _ in rec.calls)
    print(f"killed worker pid {killed[0]}; progress {done}; {elapsed:.1f} s on the cluster")


# ------------------------------------------------------------------ --scheduler


def _run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_sweep_on_a_scheduler_equals_workers_0(tmp_path, cluster, capsys):
    f = _small_file(tmp_path)
    args = ["sweep", f, "--grid", "eta=0.05:0.2:4", "--grid", "l3=1.5,1.9", "--seeds", "2"]
    rc, _, err = _run(args + ["--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "d.csv")], capsys)
    assert rc == 0, err
    assert f"sweep: on the dask cluster at {cluster.scheduler_address}: 2 workers, 2 threads" in err
    rc, _, err = _run(args + ["--workers", "0", "--out", str(tmp_path / "l.csv")], capsys)
    assert rc == 0, err
    assert (tmp_path / "d.csv").read_bytes() == (tmp_path / "l.csv").read_bytes()
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".checkpoint")]


def test_cli_attack_on_a_scheduler_equals_workers_0(tmp_path, cluster, capsys):
    f = _small_file(tmp_path, steps=60)
    args = ["attack", f, "--fdi-bound", "0.1", "--evaluations", "6", "--optimizer", "random", "--schemes",
            "resilient", "--no-baseline"]
    rc, _, err = _run(args + ["--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "d")], capsys)
    assert rc == 0, err
    rc, _, err = _run(args + ["--out", str(tmp_path / "l")], capsys)
    assert rc == 0, err
    for name in ("history.csv", "worst.toml"):
        assert (tmp_path / "d" / name).read_bytes() == (tmp_path / "l" / name).read_bytes(), name


def test_cli_design_on_a_scheduler_equals_workers_0(tmp_path, cluster, capsys):
    """A small ``rmfac design`` on the cluster: its tasks go through the scheduler, and the folder equals
    that of ``--workers 0`` (the gains, every value of result.json but the timings and the executor's
    name, design.toml and worst.toml)."""
    from test_design_cli import _timeless

    f = _small_file(tmp_path, steps=60)
    args = ["design", f, "--fdi-bound", "0.1", "--gains", "eta,mu", "--evaluations", "60", "--inner-evaluations",
            "16", "--verify-evaluations", "16"]
    transitions = cluster.scheduler.transition_counter
    rc, _, err = _run(args + ["--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "d")], capsys)
    assert rc == 0, err
    assert f"design: on the dask cluster at {cluster.scheduler_address}: 2 workers, 2 threads" in err
    assert cluster.scheduler.transition_counter > transitions          # the simulations ran on the cluster
    rc, _, err = _run(args + ["--workers", "0", "--out", str(tmp_path / "l")], capsys)
    assert rc == 0, err
    assert "dask" not in err
    on_cluster, here = (json.loads((tmp_path / d / "result.json").read_text()) for d in ("d", "l"))
    assert list(on_cluster["gains"]) == ["eta", "mu"] and on_cluster["gains"] == here["gains"]
    assert (on_cluster["worst_value"], on_cluster["design_value"], on_cluster["own"]) == \
        (here["worst_value"], here["design_value"], here["own"])
    assert (on_cluster["settings"].pop("executor"), here["settings"].pop("executor")) == ("Client", None)
    assert _timeless(on_cluster) == _timeless(here)
    for name in ("design.toml", "worst.toml"):
        assert (tmp_path / "d" / name).read_bytes() == (tmp_path / "l" / name).read_bytes(), name
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".checkpoint")]


@pytest.mark.parametrize("command", ["sweep", "attack"])
def test_cli_scheduler_and_workers_are_exclusive(tmp_path, capsys, command):
    f = _small_file(tmp_path)
    extra = ["--grid", "eta=0.1,0.2", "--out", str(tmp_path / "s.csv")] if command == "sweep" else \
        ["--fdi-bound", "0.1", "--out", str(tmp_path / "a")]
    rc, out, err = _run([command, f, *extra, "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], capsys)
    assert rc == 2 and out == ""
    assert err.strip().splitlines()[-1] == ("rmfac: error: --scheduler tcp://127.0.0.1:8786 and --workers 2: give one "
                                            "of the two (a dask cluster or processes here)")
    assert os.listdir(tmp_path) == ["lf.toml"]


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_cli_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import rmfac.cli.workers as workers

    monkeypatch.setattr(workers, "CONNECT_TIMEOUT", 2.0)
    f = _small_file(tmp_path)
    address = f"tcp://127.0.0.1:{_free_port()}"                  # nobody listens there
    rc, out, err = _run(["sweep", f, "--grid", "eta=0.1,0.2", "--scheduler", address, "--out",
                         str(tmp_path / "s.csv")], capsys)
    lines = err.strip().splitlines()
    assert rc == 2 and out == "" and "Traceback" not in err
    assert lines[-1].startswith(f"rmfac: error: --scheduler {address}: no dask scheduler answered within 2 s (")
    assert lines[-1].endswith("start one with `dask scheduler` and give the address it prints")
    assert os.listdir(tmp_path) == ["lf.toml"]


def test_cli_scheduler_without_dask_is_one_line(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)         # `import distributed` fails as if not installed
    f = _small_file(tmp_path)
    rc, out, err = _run(["sweep", f, "--grid", "eta=0.1,0.2", "--scheduler", "tcp://127.0.0.1:8786", "--out",
                         str(tmp_path / "s.csv")], capsys)
    assert rc == 2 and out == ""
    assert err.strip().splitlines()[-1] == ('rmfac: error: --scheduler tcp://127.0.0.1:8786: needs dask.distributed, '
                                            'which is not installed (pip install "rmfac[distributed]", or '
                                            '"dask[distributed]")')
    assert os.listdir(tmp_path) == ["lf.toml"]


def test_the_dask_example_runs():
    """examples/dask_cluster.py (run by the docs build), shortened."""
    import importlib.util

    pytest.importorskip("distributed")
    path = os.path.join(os.path.dirname(LF), "..", "dask_cluster.py")
    spec = importlib.util.spec_from_file_location("dask_cluster", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    on_cluster, here, seen, killed = mod.main(steps=100, points=6, seeds=2)
    assert on_cluster.csv_text() == here.csv_text() and len(killed) == 1 and not alive(killed[0])
    assert seen == list(range(7))


def test_cluster_failures_are_told_from_errors_of_the_work(client):
    from rmfac.cli.workers import cluster_failure

    address = client.scheduler.address
    assert cluster_failure(client, ValueError("eta: got -1")) is None                 # the work's own: raised
    assert cluster_failure(None, OSError("gone")) is None                              # not on a cluster
    assert cluster_failure(client, OSError("Timed out"), "/x/s.csv.checkpoint") == (
        f"the dask cluster at {address} failed (OSError: Timed out); the completed chunks are saved in "
        f"/x/s.csv.checkpoint; the same command with --resume continues (on this cluster, another, or without one)")
    assert cluster_failure(client, ModuleNotFoundError("No module named 'rmfac'")) == (
        f"the workers of the dask cluster at {address} cannot run the tasks (ModuleNotFoundError: No module named "
        f"'rmfac'): install the same rmfac and Python packages there")


# ------------------------------------------------------------------ the docs' walk-through, with the dask commands


def _dask(args, log):
    """A ``dask`` command (scheduler or worker) in its own process group, its output to ``log``."""
    import shutil
    import subprocess
    import sys

    exe = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
    if exe is None:
        pytest.skip("no dask command")
    return subprocess.Popen([exe, *args], stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)            # the command and the processes it started
    proc.wait(30)


def _scheduler(tmp_path, name):
    log = open(tmp_path / f"{name}.log", "w+")
    proc = _dask(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"], log)
    end = time.monotonic() + WAIT
    while time.monotonic() < end:
        text = open(tmp_path / f"{name}.log").read()
        if "Scheduler at:" in text:
            address = text.split("Scheduler at:")[1].split()[0]
            workers = _dask(["worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
                            open(tmp_path / f"{name}-workers.log", "w"))
            return address, proc, workers
        assert proc.poll() is None, text
        time.sleep(0.1)
    raise AssertionError("the scheduler did not start")


@pytest.mark.slow
def test_scheduler_lost_then_resumed_on_another_cluster(tmp_path):
    """docs/dask.rst end to end: `dask scheduler` + `dask worker`, `rmfac sweep --scheduler`, the scheduler
    killed once a chunk is saved (one line, status 1, the checkpoint kept), `--resume` on a new cluster;
    the CSV equals that of `--workers 0` byte for byte."""
    import subprocess
    import sys

    f = _small_file(tmp_path, steps=600)
    base = [sys.executable, "-m", "rmfac.cli.commands", "sweep", f, "--grid", "eta=0.02:0.3:40", "--seeds", "4"]
    cp = tmp_path / "d.csv.checkpoint"
    procs = []
    try:
        address, *ps = _scheduler(tmp_path, "first")
        procs += ps
        run = subprocess.Popen(base + ["--scheduler", address, "--out", str(tmp_path / "d.csv")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        end = time.monotonic() + WAIT
        while time.monotonic() < end and run.poll() is None and \
                not (cp.is_dir() and any(n.startswith("chunk-") for n in os.listdir(cp))):
            time.sleep(0.05)
        _stop(ps[0])                                   # the scheduler, killed
        out, err = run.communicate(timeout=WAIT)
        assert run.returncode == 1, err
        last = [line for line in err.replace("\r", "\n").splitlines() if line.strip()][-1]
        assert last.startswith(f"rmfac: error: the dask cluster at {address} failed (") and "Traceback" not in err
        assert last.endswith(f"the completed chunks are saved in {cp}; the same command with --resume continues (on "
                             f"this cluster, another, or without one)")
        assert not (tmp_path / "d.csv").exists() and any(n.startswith("chunk-") for n in os.listdir(cp))
        for p in ps:
            _stop(p)
        address, *ps = _scheduler(tmp_path, "second")
        procs += ps
        done = subprocess.run(base + ["--scheduler", address, "--out", str(tmp_path / "d.csv"), "--resume"],
                              capture_output=True, text=True, timeout=WAIT * 2)
        assert done.returncode == 0, done.stderr
    finally:
        for p in procs:
            _stop(p)
    local = subprocess.run(base + ["--out", str(tmp_path / "l.csv")], capture_output=True, text=True, timeout=WAIT * 2)
    assert local.returncode == 0, local.stderr
    assert (tmp_path / "d.csv").read_bytes() == (tmp_path / "l.csv").read_bytes()
    assert not cp.exists()
