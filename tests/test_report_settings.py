"""rmfac report trusts nothing in the sweep's JSON: no path recorded there is opened, every setting is
checked, an oversized file is not read."""
import json

from rmfac.analysis.report.sweep_data import read_sweep
from rmfac.analysis.sweeps import sweep

import rmfac
from rmfac.cli.commands import main


def _sweep_files(tmp_path):
    sw = sweep(rmfac.paper_scenario("leader-follower", steps=60), {"eta": [0.1, 0.2]})
    csv_path, json_path = sw.save(tmp_path / "sw.csv")
    return csv_path, json_path


def _edit(json_path, **settings):
    d = json.loads(open(json_path).read())
    d["settings"].update(settings)
    d["settings"] = {k: v for k, v in d["settings"].items() if v != "<drop>"}
    open(json_path, "w").write(json.dumps(d))


def test_a_recorded_scenario_file_is_never_opened(tmp_path, monkeypatch):
    csv_path, json_path = _sweep_files(tmp_path)
    _edit(json_path, scenario="<drop>", scenario_file="/dev/zero")
    opened = []
    import builtins
    real_open = builtins.open
    monkeypatch.setattr(builtins, "open", lambda f, *a, **k: (opened.append(str(f)), real_open(f, *a, **k))[1])
    assert main(["report", str(csv_path), "--out", str(tmp_path / "rep")]) == 0
    assert "/dev/zero" not in opened
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "Certificate not computed: the sweep's JSON holds no scenario" in md


def test_bad_settings_are_ignored_with_the_reason(tmp_path):
    csv_path, json_path = _sweep_files(tmp_path)
    for key, bad, expected in [("margin", "x", "a number in [0, 1)"), ("seeds", -3, "a whole number >= 0"),
                               ("grid", {"eta": ["a"]}, "gain name -> list of numbers"),
                               ("scenario", [1, 2], "a table")]:
        _edit(json_path, **{key: bad})
        sw = read_sweep(str(csv_path))
        note = sw.settings_note
        assert sw.settings is None and f"settings.{key} = " in note and expected in note, note
        _sweep_files(tmp_path)


def test_an_oversized_json_is_not_read(tmp_path, monkeypatch):
    import rmfac.analysis.report.sweep_data as rd

    csv_path, json_path = _sweep_files(tmp_path)
    monkeypatch.setattr(rd, "MAX_JSON_BYTES", 100)
    sw = read_sweep(str(csv_path))
    assert sw.settings is None and "larger than" in sw.settings_note
