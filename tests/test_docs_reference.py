"""The reference pages name every key of the files the commands write, so that they cannot go stale:
the certificate's ``figures`` (docs/certificates.rst), SWEEP.json (docs/certificates.rst), the Monte
Carlo CSV and the attack study's result.json (docs/outputs.rst), and the limits of rmfac._checks / rmfac.memory
(docs/scenario.rst). Each test writes a real file with the ``rmfac`` command (a few dozen steps)."""
import json
import os
import re

import pytest

from rmfac import _checks
from rmfac.cli.commands import main

ROOT = os.path.join(os.path.dirname(__file__), "..")
LL = os.path.join(ROOT, "examples", "scenarios", "leaderless.toml")
LF = os.path.join(ROOT, "examples", "scenarios", "leader_follower.toml")


def _page(name):
    with open(os.path.join(ROOT, "docs", name), encoding="utf-8") as fh:
        return fh.read()


def _named(text):
    """Every ``literal`` of a page (the way the pages name keys)."""
    return set(re.findall(r"``([^`]+)``", text))


def _keys(d, depth):
    """Keys of a dict and of its dict values, ``depth`` levels down."""
    out = set()
    for k, v in d.items():
        out.add(k)
        if depth > 1 and isinstance(v, dict):
            out |= _keys(v, depth - 1)
    return out


def test_certificate_figures_are_documented(tmp_path):
    out = tmp_path / "c.json"
    assert main(["certify", LL, "--steps", "60", "--out", str(out)]) == 0
    cert = json.loads(out.read_text())
    text = _page("certificates.rst")
    figures = text.split("The ``figures`` object")[1].split("The sweep files")[0]
    assert "bounds" in cert["figures"]          # a finite run of >= 3 steps has them
    missing = sorted(_keys(cert["figures"], 3) - _named(figures))
    assert not missing, f"docs/certificates.rst does not name the figures keys {missing}"
    top = text.split("The certificate file")[1].split("The ``figures`` object")[0]
    assert not sorted(set(cert) - _named(top))


def test_sweep_json_is_documented(tmp_path):
    out = tmp_path / "sw.csv"
    assert main(["sweep", LF, "--steps", "40", "--grid", "eta=0.1,0.2", "--out", str(out)]) == 0
    d = json.loads((tmp_path / "sw.json").read_text())
    text = _page("certificates.rst").split("The sweep files")[1]
    assert set(d) == {"settings", "rows"}
    assert not sorted(set(d["settings"]) - _named(text))
    assert not sorted(set(d["rows"][0]) - {"eta"} - _named(text))
    assert {d["rows"][0][k] for k in ("passes_sweep_checks", "run_finite")} <= {True, False}


def test_montecarlo_csv_is_documented(tmp_path):
    out = tmp_path / "mc.csv"
    assert main(["montecarlo", LF, "--steps", "40", "--seeds", "2", "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    text = _page("outputs.rst").split("``rmfac montecarlo``\n---")[1].split("``rmfac attack``\n---")[0]
    assert not sorted(set(header) - _named(text))
    listed = []                     # the column terms of the definition list, in the CSV's order
    for line in re.findall(r"^(``\w+``(?:, ``\w+``)*)$", text, re.M):
        listed += re.findall(r"``(\w+)``", line)
    assert listed == header


def test_attack_result_json_is_documented(tmp_path):
    out = tmp_path / "att"
    assert main(["attack", LF, "--steps", "40", "--evaluations", "4", "--optimizer", "random",
                 "--schemes", "resilient", "--no-baseline", "--out", str(out)]) == 0
    d = json.loads((out / "result.json").read_text())
    text = _page("outputs.rst").split("``rmfac attack``\n---")[1]
    assert not sorted(set(d) - _named(text))
    assert not sorted(set(d["files"]) - _named(text))


def test_limits_are_documented():
    text = _page("scenario.rst")
    assert ".. rmfac-limits::" in text              # the table generated from rmfac._checks / rmfac.memory
    assert "integer in :math:`[1, 2^{31} - 1]`" in text and _checks.MAX_STEPS == 2 ** 31 - 1
    # the stricter nesting limit inside an FDI entry or a DoS block is a literal of rmfac.model.attacks
    with open(os.path.join(ROOT, "rmfac", "model", "attacks", "files.py"), encoding="utf-8") as fh:
        depths = set(re.findall(r"check_tree\(\w+, \w+, max_depth=(\d+)\)", fh.read()))
    assert len(depths) == 1
    assert f"at most {depths.pop()} levels, counting the entry's own table" in " ".join(text.split())


@pytest.mark.parametrize("name", ["MAX_STEPS", "MAX_AGENTS", "MAX_DEPTH", "MAX_ELEMENTS", "MAX_FILE_BYTES",
                                  "MEMORY_FRACTION"])
def test_limits_table_has_every_constant(name):
    import sys

    sys.path.insert(0, os.path.join(ROOT, "docs", "_ext"))
    try:
        import rmfac_docs
    finally:
        sys.path.pop(0)
    assert name in {const for _, _, const in rmfac_docs.limit_rows()}


def test_controller_keys_are_documented():
    """Every key a scenario file's ``[controller]`` can hold (all gains written, the remedies included) has
    its row in docs/scenario.rst, and the algorithm page defines the remedies."""
    from rmfac import paper_scenario

    d = paper_scenario("leaderless", steps=5).to_dict(all_gains=True)["controller"]
    assert {"hold_decay", "du_limit"} <= set(d)
    text = _page("scenario.rst").split("``[controller]``\n---")[1].split(".. _scenario-limits:")[0]
    missing = sorted(set(d) - {"eps1", "eps2", "eta", "rho", "lambda", "mu"} - _named(text))
    assert not missing, f"docs/scenario.rst [controller] does not name {missing}"
    remedies = _page("algorithm.rst").split(".. _remedies:")[1].split(".. _paper-signals:")[0]
    assert {"hold_decay", "du_limit"} <= _named(remedies)
