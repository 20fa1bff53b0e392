"""The status lines of ``rmfac certify`` and ``rmfac report`` (analysis/cli.py): one line on stderr per phase that
may take seconds, and every status call stops on a pending Ctrl-C."""
import json
import os

import pytest

from analysis import cli
from analysis.verdicts import CERTIFIED, NOT_CERTIFIED
from rmfac import interrupt
from rmfac.cli import main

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
