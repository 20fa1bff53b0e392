"""One vocabulary: the check names, their roles and the sweep columns are the same in rmfac.analysis.verdicts,
the certify JSON, the sweep CSV and the docs page, and the README copies none of them (the report is
checked in test_analysis_report)."""
import json
import os
import re

import pytest
from rmfac.analysis.sweeps import COLUMNS
from rmfac.analysis.verdicts import CHECKS, REQUIRED, STATUSES, SWEEP_CHECKS, SWEEP_PASS

from rmfac.cli.commands import main

ROOT = os.path.join(os.path.dirname(__file__), "..")
LF = os.path.join(ROOT, "examples", "scenarios", "leader_follower.toml")


def _docs():
    with open(os.path.join(ROOT, "docs", "certificates.rst")) as fh:
        return fh.read()


def test_docs_table_is_the_vocabulary():
    rows = re.findall(r"^   \* - ``(\w+)``\n     - (.+)\n     - (required|diagnostic)$", _docs(), re.M)
    assert [(k, n) for k, n, _ in rows] == list(CHECKS.items())
    assert [k for k, _, role in rows if role == "required"] == [k for k in CHECKS if k in REQUIRED]


def test_docs_sweep_columns_and_statuses():
    text = _docs().split("The sweep files")[1]
    listed = []                 # the column terms of the definition list, in order (one line may name several)
    for line in re.findall(r"^(``\w+``(?:, ``\w+``)*)$", text, re.M):
        listed += re.findall(r"``(\w+)``", line)
    assert listed == ["point", *COLUMNS]            # the per-gain columns sit between point and seeds
    status_text = _docs().split("Status names")[1].split("The certificate file")[0]
    assert re.findall(r"^``([\w ]+)``$", status_text, re.M) == list(STATUSES)


def test_readme_leaves_the_vocabulary_to_the_docs():
    """The table has one home, docs/certificates.rst (checked above): the README links it and copies
    no check name, so it cannot drift from the vocabulary."""
    with open(os.path.join(ROOT, "README.md")) as fh:
        text = fh.read()
    assert "](docs/certificates.rst)" in text
    copied = [k for k in [*CHECKS, SWEEP_PASS] if re.search(rf"\b{k}\b", text)]
    assert not copied, f"README.md copies the check names {copied}: link docs/certificates.rst instead"


@pytest.mark.slow
def test_certify_json_and_sweep_csv_use_the_vocabulary(tmp_path):
    cert = tmp_path / "c.json"
    assert main(["certify", LF, "--steps", "200", "--out", str(cert)]) == 0
    d = json.loads(cert.read_text())
    for c in d["conditions"]:
        assert CHECKS[c["key"]] == c["name"] and c["required"] == (c["key"] in REQUIRED)
    assert {c["key"] for c in d["conditions"] if c["required"]} == set(REQUIRED)
    assert d["verdict"] == ("certified" if all(c["holds"] for c in d["conditions"] if c["required"])
                            else "not certified")
    sw = tmp_path / "sw.csv"
    assert main(["sweep", LF, "--steps", "100", "--grid", "eta=0.1,0.2", "--out", str(sw)]) == 0
    header = sw.read_text().splitlines()[0].split(",")
    assert header == ["point", "eta", *COLUMNS]
    assert [h for h in header if h in CHECKS or h == SWEEP_PASS] == [SWEEP_PASS, *SWEEP_CHECKS]
    assert "certified" not in " ".join(header)
