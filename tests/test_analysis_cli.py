"""The status lines of ``rmfac certify`` and ``rmfac report`` (analysis/cli.py): one line on stderr per phase that
may take seconds, and every status call stops on a pending Ctrl-C."""
import json
import os

import pytest
from rmfac.analysis import cli
from rmfac.analysis.verdicts import CERTIFIED, NOT_CERTIFIED

from rmfac import interrupt
from rmfac.cli.commands import main

LF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples", "scenarios", "leader_follower.toml")


def test_certify_prints_its_phases_on_stderr(tmp_path, capsys):
    out = tmp_path / "cert.json"
    assert main(["certify", LF, "--steps", "200", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    status = [ln for ln in cap.err.splitlines() if ln.startswith("certify: ")]
    assert status == ["certify: simulating 200 steps (batch engine)",
                      "certify: checking the conditions (gamma, PPJM, eta-mu region, observer map and gain box SDP, "
                      "DoS, bound)",
                      f"certify: writing {out}"]
    assert json.loads(out.read_text())["verdict"] in (CERTIFIED, NOT_CERTIFIED)
    assert "certify:" not in cap.out          # the table and the file name on stdout, the status on stderr


def test_a_status_call_stops_on_a_pending_interrupt(capsys, monkeypatch):
    status = cli._status("report")
    status("figure 1/2: a.png")
    assert capsys.readouterr().err == "report: figure 1/2: a.png\n"
    monkeypatch.setattr(interrupt, "_pending", 2)    # SIGINT received (and maybe swallowed by a C callback)
    with pytest.raises(interrupt.Interrupted):
        status("figure 2/2: b.png")
    assert capsys.readouterr().err == ""


def test_certify_stops_between_agents_on_a_pending_signal(tmp_path, capsys, monkeypatch):
    """A SIGTERM that arrives during an agent's work (and whose exception was swallowed) ends certify at the
    next agent: one line, status 143, no certificate file."""
    import importlib

    # the module (rmfac.analysis.certify is the function)
    mod = importlib.import_module("rmfac.analysis.certificates")
    monkeypatch.setattr(interrupt, "_pending", None)
    calls = []
    real = mod.common_norm

    def common_norm(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            interrupt._pending = 15               # the handler ran, its exception lost in C code
        return real(*a, **kw)

    monkeypatch.setattr(mod, "common_norm", common_norm)
    out = tmp_path / "cert.json"
    assert main(["certify", LF, "--steps", "60", "--out", str(out)]) == 143
    assert len(calls) == 2 and not out.exists()
    err = capsys.readouterr().err
    assert err.rstrip().endswith("rmfac: interrupted")


def test_certify_reports_per_agent_progress_and_the_bars_check_for_interrupts(capsys, monkeypatch):
    from rmfac.analysis import certify

    import rmfac

    res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=40), engine="batch")
    seen = []
    certify(res, progress=lambda phase, done, total: seen.append((phase, done, total)))
    N = res.y.shape[1]
    for phase in ("gamma", "PPJM", "eta-mu region", "DoS", "bound"):
        done = [d for p, d, t in seen if p == phase]
        assert all(t == N for p, d, t in seen if p == phase)
        assert set(done) == set(range(N + 1)), phase          # before the work, between agents, at the end
    assert any(t is None for _, _, t in seen)                   # the one-piece phases
    bars = cli._phase_bars("certify")
    bars("gamma", 0, 3)
    bars("gamma", 3, 3)
    bars("observer map and gain box (SDP)", 0, None)
    bars.close()
    err = capsys.readouterr().err
    assert "certify: gamma" in err and "3/3" in err and "certify: observer map and gain box (SDP)\n" in err
    monkeypatch.setattr(interrupt, "_pending", 2)
    with pytest.raises(interrupt.Interrupted):
        cli._phase_bars("certify", enabled=False)("DoS", 1, 3)


def test_a_solver_failure_is_one_line_not_a_traceback(tmp_path, capsys, monkeypatch):
    import importlib

    from rmfac.analysis.errors import SolverFailure

    import rmfac

    mod = importlib.import_module("rmfac.analysis.certificates")

    def largest_margin(*a, **kw):
        raise SolverFailure("largest_margin slack LP at c = 0.5: Clarabel failed")

    monkeypatch.setattr(mod, "largest_margin", largest_margin)
    res = mod.certify(rmfac.simulate(rmfac.paper_scenario("leaderless", steps=30), engine="batch"))
    assert res.figures["eta_mu"]["status"] == "solver failed" and any("Clarabel failed" in n for n in res.notes)

    def observer_gain_box(*a, **kw):
        raise SolverFailure("gain box SDP: Clarabel failed")

    monkeypatch.setattr(mod, "observer_gain_box", observer_gain_box)
    out = tmp_path / "c.json"
    assert main(["certify", LF, "--steps", "30", "--out", str(out)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == f"rmfac: error: {LF}: certify: gain box SDP: Clarabel failed" and not out.exists()
    assert not any("Traceback" in ln for ln in err)
