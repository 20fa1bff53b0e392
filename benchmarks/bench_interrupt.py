"""How fast commands stop: SIGINT and SIGTERM to every long-running command mid-run (sweep and attack
with --workers 2, montecarlo, simulate --engine control, certify, reproduce); prints the time from the
signal to the exit, the exit status, whether any worker process is left and whether the output was
written (issue goal: within 2 s, 130 / 143, none left, no output; a checkpoint folder may stay).

    python benchmarks/bench_interrupt.py [--repeat 3]
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
LF = os.path.join(HERE, "..", "examples", "scenarios", "leader_follower.toml")
RMFAC = [shutil.which("rmfac")] if shutil.which("rmfac") else [sys.executable, "-m", "rmfac.cli.commands"]
COMMANDS = {       # name: (arguments, output)
    "sweep --workers 2": (["sweep", LF, "--grid", "eta=0.02:0.3:800", "--seeds", "10", "--workers", "2"], "r.csv"),
    "sweep": (["sweep", LF, "--grid", "eta=0.02:0.3:800", "--seeds", "10"], "r.csv"),
    "attack --workers 2": (["attack", LF, "--evaluations", "20000", "--workers", "2"], "att"),
    "montecarlo": (["montecarlo", LF, "--seeds", "200000"], "mc.csv"),
    "simulate 10,000 agents": (["simulate", os.path.join(HERE, "large_network.toml")], "r.npz"),
    "simulate --engine control": (["simulate", LF, "--engine", "control", "--steps", "20000"], "r.npz"),
    "certify --engine control": (["certify", LF, "--engine", "control", "--steps", "20000"], "c.json"),
    "reproduce": (["reproduce", "--steps", "20000"], "rep"),
}


def workers(pid):
    out = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{name}/cmdline", "rb") as fh:
                cmd = fh.read()
        except (OSError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmd:
            out.append(int(name))
    return out


def alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def one(args, out_name, sig, out_dir):
    out = os.path.join(out_dir, out_name)
    proc = subprocess.Popen(RMFAC + args + ["--out", out], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    want = 2 if "--workers" in args else 0
    end = time.monotonic() + 300
    pool = []
    while time.monotonic() < end and proc.poll() is None:          # running (and, for a pool, both workers up)
        pool = workers(proc.pid)
        if len(pool) >= want:
            break
        time.sleep(0.05)
    time.sleep(2.0)
    if proc.poll() is not None:
        return None
    t = time.monotonic()
    proc.send_signal(sig)
    rc = proc.wait(120)
    took = time.monotonic() - t
    time.sleep(0.5)
    return took, rc, sum(alive(p) for p in pool), os.path.exists(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", nargs="*", metavar="NAME", help="the commands to measure (default: all)")
    a = ap.parse_args()
    print(f"{'command':<28}{'signal':<9}{'stop (s)':>10}{'status':>8}{'workers left':>14}{'output':>8}")
    for name, (args, out_name) in COMMANDS.items():
        if a.only and name.split()[0] not in a.only:
            continue
        for sig in (signal.SIGINT, signal.SIGTERM):
            for _ in range(a.repeat):
                with tempfile.TemporaryDirectory() as d:
                    r = one(args, out_name, sig, d)
                if r is None:
                    print(f"{name:<28}{sig.name:<9}  ended before the signal")
                    continue
                took, rc, left, written = r
                print(f"{name:<28}{sig.name:<9}{took:>10.3f}{rc:>8}{left:>14}{'yes' if written else 'no':>8}")


if __name__ == "__main__":
    main()
