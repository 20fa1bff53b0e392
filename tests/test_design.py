"""The min-max design end to end (rmfac.analysis.design) on a short leader-follower run and a small budget:
the chosen gains and designed scenario, the worst attack replayed on both engines, the verification and
baseline searches, the trade-off points re-simulated one by one, the certificate, checkpoint and resume,
and bad arguments refused before any simulation."""
import importlib
import json
import math
import tomllib

import numpy as np
import pytest
from rmfac.analysis.attack.budget import AttackBudget
from rmfac.analysis.attack.search import AttackResult, AttackSearch
from rmfac.analysis.certificates import certify
from rmfac.analysis.robust.box import GainBox
from rmfac.analysis.robust.search import DesignResult, current_gains, design

import rmfac
from rmfac.errors import CheckpointError
from rmfac.model import gains as gains_mod

STEPS = 200      # the first DoS interval [150, 190) lies inside: the budget has DoS and FDI
GAINS = ["eta", "mu", "hold_decay", "du_limit"]
KW = dict(gains=GAINS, evaluations=360, inner_evaluations=32, verify_evaluations=128, restarts=1, refine=False,
          seed=4)
OBJ = "tail_max_xi"
evaluate_module = importlib.import_module("rmfac.analysis.attack.evaluate")
# the design's gains lie outside the theorem's intervals on purpose (the remedies); the warning is tested elsewhere
pytestmark = pytest.mark.filterwarnings("ignore::rmfac.errors.GainRangeWarning")


def _scenario():
    return rmfac.paper_scenario("leader-follower", steps=STEPS)


def _budget(sc):
    return AttackBudget.of(sc, tau_d=100, t_a=10)


def _value(sc, engine="batch"):
    return rmfac.simulate(sc, engine=engine).metric_values()[OBJ]


def _clean(gains):
    """The scenario without attack with ``gains``: an independent path to the nominal value."""
    return rmfac.paper_scenario("leader-follower", steps=STEPS, attacks="none").with_gains(gains)


@pytest.fixture(scope="module")
def res():
    sc = _scenario()
    return sc, _budget(sc), design(sc, _budget(sc), **KW)


def test_the_chosen_gains_and_the_designed_scenario(res):
    sc, _, r = res
    assert isinstance(r, DesignResult)
    assert list(r.gains) == GAINS
    box = GainBox(GAINS)
    for n, v in r.gains.items():
        lo, hi = box.bounds(n)
        assert lo <= v <= hi, n
    assert r.box == {"within": "accepted", "gains": box.describe()}
    # the designed scenario: the file's scenario with the chosen gains, its own attack kept, nothing else changed
    assert r.scenario.to_dict(all_gains=True) == sc.with_gains(r.gains).to_dict(all_gains=True)
    assert current_gains(r.scenario, GAINS) == r.gains
    d0, d1 = sc.to_dict(), r.scenario.to_dict()
    assert {k: v for k, v in d0.items() if k != "controller"} == {k: v for k, v in d1.items() if k != "controller"}
    # nominal and own attack of the chosen gains, by other paths (the scenario without attack; the designed file)
    assert r.nominal == _value(_clean(r.gains))
    assert r.own == _value(r.scenario)
    assert r.settings["spent"] <= KW["evaluations"] and r.settings["stopped"] in ("stalled", "evaluations")
    assert r.settings["own_attack_counted"] is True
    assert r.design_value >= r.own and r.design_value >= r.nominal     # both attacks are in the counted archive
    # the limit: under the scenario's own attack at most 10 % worse than the first incumbent (the file's gains)
    assert r.settings["own_slack"] == 0.1
    assert r.settings["own_limit"] == pytest.approx(1.1 * r.tradeoff[0]["own"], rel=1e-15)
    assert r.own <= r.settings["own_limit"]


def test_the_worst_attack_replays_on_both_engines(res):
    _, budget, r = res
    assert isinstance(r.worst, AttackResult)
    assert r.worst.best_value == r.verification["best_value"]
    assert current_gains(r.worst.scenario, GAINS) == r.gains
    assert abs(_value(r.worst.scenario, "batch") - r.verification["best_value"]) <= 1e-12
    assert abs(_value(r.worst.scenario, "control") - r.verification["best_value"]) <= 1e-12
    # from its TOML text too, and the replayed attack lies inside the budget
    assert _value(rmfac.scenario_from_dict(tomllib.loads(r.worst.toml))) == _value(r.worst.scenario)
    run = rmfac.simulate(r.worst.scenario)
    assert budget.check(run.arrays["dos"], run.arrays["delta"])["ok"]
    assert r.worst_value == max(r.design_value, r.verification["best_value"])


def test_verification_and_baseline_are_fresh_searches_with_another_seed(res):
    sc, budget, r = res
    seed = KW["seed"] + 1000
    assert r.verification == {"best_value": r.worst.best_value, "evaluations": KW["verify_evaluations"],
                              "seed": seed}
    # the same search, made here on its own: the verification is a search of 4 x inner evaluations, another seed
    search = AttackSearch(budget, objective=OBJ, evaluations=KW["verify_evaluations"], seed=seed, compare=False)
    assert search.run(r.scenario).best_value == r.verification["best_value"]
    b = r.baseline
    assert b["gains"] == current_gains(sc, GAINS) and b["gains"]["du_limit"] == math.inf
    assert b["verification"]["seed"] == seed and b["verification"]["evaluations"] == KW["verify_evaluations"]
    assert b["verification"]["best_value"] == search.run(sc).best_value
    assert abs(_value(b["result"].scenario) - b["verification"]["best_value"]) <= 1e-12
    assert b["nominal"] == _value(_clean(b["gains"])) and b["own"] == _value(sc)
    assert b["design_value"] >= b["own"]           # the own attack is in the archive the baseline is measured on


def test_the_tradeoff_points_are_what_their_gains_give(res):
    _, _, r = res
    assert len(r.tradeoff) >= 2
    first = r.tradeoff[0]                          # the first incumbent: the scenario's gains (du_limit on the box)
    assert first["round"] == 0 and first["gains"]["du_limit"] == GainBox(["du_limit"]).bounds("du_limit")[1]
    rng = np.random.default_rng(0)
    for p in [first, r.tradeoff[-1]] + [r.tradeoff[j] for j in rng.choice(len(r.tradeoff), 3, replace=False)]:
        assert set(p) == {"gains", "worst", "nominal", "own", "within", "restart", "round", "evaluations"}
        assert p["within"] == (p["own"] <= r.settings["own_limit"])
        assert p["nominal"] == _value(_clean(p["gains"]))
        assert p["own"] == _value(_scenario().with_gains(p["gains"]))
        assert p["worst"] >= max(p["nominal"], p["own"])
    assert [p["evaluations"] for p in r.tradeoff] == sorted(p["evaluations"] for p in r.tradeoff)
    # the chosen gains are among the candidates, with the lowest worst case of those of the last round's archive
    chosen = [p for p in r.tradeoff if p["gains"] == r.gains]
    assert chosen and min(p["worst"] for p in chosen) <= r.design_value


def test_the_certificate_names_the_gains_outside_the_theorem(res):
    _, _, r = res
    cert = certify(rmfac.simulate(r.scenario), tau_d=100, t_a=10)
    assert r.certificate["verdict"] == cert.verdict
    outside = [n for n in ("hold_decay", "du_limit") if not gains_mod.inside(r.gains[n], gains_mod.GAINS[n].theorem)]
    assert "du_limit" in outside                    # a finite limit: always outside the theorem's {inf}
    assert [e.split(" = ")[0] for e in r.certificate["outside_theorem"]] == outside
    for e in r.certificate["outside_theorem"]:
        name = e.split(" = ")[0]
        assert e == (f"{name} = {r.gains[name]:g} (theorem: "
                     f"{gains_mod.interval_text(gains_mod.GAINS[name].theorem)})")
    assert cert.verdict == "not certified" and not cert.holds("theorem_controller")


def test_the_summary_is_json(res):
    _, _, r = res
    s = r.summary(inf_text=True)
    text = json.dumps(s, allow_nan=False)
    back = json.loads(text)
    assert back["gains"] == r.gains and back["verification"] == r.verification
    assert back["baseline"]["verification"] == r.baseline["verification"]
    assert back["baseline"]["gains"]["du_limit"] == "inf"


def test_without_the_limit_the_worst_case_alone():
    sc = _scenario()
    r = design(sc, _budget(sc), gains=["eta", "hold_decay"], evaluations=150, inner_evaluations=16,
               verify_evaluations=16, own_slack=math.inf)
    assert r.settings["own_limit"] == math.inf and all(p["within"] for p in r.tradeoff)


def test_theorem_box_keeps_the_gains_inside_the_theorem():
    sc = _scenario()
    r = design(sc, _budget(sc), gains=["eta", "rho", "l3"], within="theorem", evaluations=120, inner_evaluations=16,
               verify_evaluations=16)
    for n, v in r.gains.items():
        assert gains_mod.inside(v, gains_mod.GAINS[n].theorem), (n, v)
    assert r.certificate["outside_theorem"] == []


def _counting(monkeypatch):
    calls = []
    real = evaluate_module.evaluate_attacks

    def run(scenario, attacks, *args, **kwargs):
        calls.append(len(attacks))
        return real(scenario, attacks, *args, **kwargs)

    monkeypatch.setattr(evaluate_module, "evaluate_attacks", run)
    return calls


class Stop(Exception):
    pass


def test_an_interrupted_design_resumes_to_the_same_result(tmp_path, monkeypatch):
    sc = _scenario()
    kw = dict(gains=["eta", "hold_decay"], evaluations=200, inner_evaluations=24, verify_evaluations=32, seed=2)
    calls = _counting(monkeypatch)
    whole = design(sc, _budget(sc), **kw)
    n_whole = len(calls)
    cp = tmp_path / "design.checkpoint"

    def stop_half_way(done, total):
        if done >= total / 2:
            raise Stop

    with pytest.raises(Stop):
        design(sc, _budget(sc), checkpoint=cp, progress=stop_half_way, **kw)
    saved = len([f for f in cp.iterdir() if f.name.startswith("chunk-")])
    assert saved >= 3
    calls.clear()
    again = design(sc, _budget(sc), checkpoint=cp, resume=True, **kw)
    assert len(calls) == n_whole - saved                 # every saved population taken, none simulated twice
    assert again.gains == whole.gains and again.design_value == whole.design_value
    assert again.verification == whole.verification and again.worst.toml == whole.worst.toml
    assert again.tradeoff == whole.tradeoff and again.rounds == whole.rounds and again.history == whole.history
    assert again.baseline["verification"] == whole.baseline["verification"]
    with pytest.raises(CheckpointError, match=r"other settings \(seed: 2 there, 3 now\)"):
        design(sc, _budget(sc), checkpoint=cp, resume=True, **{**kw, "seed": 3})


BAD = [
    (dict(scenario="sc.toml"), TypeError, r"^scenario: got str, expected an rmfac.Scenario"),
    (dict(budget={"fdi_amplitude": 0.1}), TypeError, r"^budget: got dict, expected an AttackBudget"),
    (dict(gains=["eta", "zeta"]), ValueError, r"^gains: 'zeta' is not a gain the design can search"),
    (dict(gains=[]), ValueError, r"^gains: got an empty list"),
    (dict(gains=["hold_decay"], within="theorem"), ValueError, r"^gains: 'hold_decay' cannot be searched within"),
    (dict(within="inside"), ValueError, r"^within: got 'inside', expected 'accepted' or 'theorem'"),
    (dict(objective="worst"), ValueError, r"^objective: got 'worst', expected one of"),
    (dict(evaluations=0), ValueError, r"^evaluations"),
    (dict(inner_evaluations=1.5), (TypeError, ValueError), r"^inner_evaluations"),
    (dict(verify_evaluations=0), ValueError, r"^verify_evaluations"),
    (dict(restarts=0), ValueError, r"^restarts"),
    (dict(restarts=50), ValueError, r"^restarts: got 50 and a refinement, expected at most evaluations = 50 loops"),
    (dict(refine="yes"), (TypeError, ValueError), r"^refine"),
    (dict(restarts=2, select_evaluations=0), ValueError, r"^select_evaluations"),
    (dict(seed=-1), ValueError, r"^seed"),
    (dict(sigma0=0), ValueError, r"^sigma0"),
    (dict(own_slack=-0.1), ValueError, r"^own_slack"),
    (dict(search={"popsize": 8}), ValueError, r"^search: 'popsize' is not a setting the design passes on"),
    (dict(resume=True), ValueError, r"^resume: True needs a checkpoint folder"),
    (dict(budget=AttackBudget(fdi_amplitude=0.0)), ValueError, r"^budget: allows no attack"),
]


@pytest.mark.parametrize("bad,kind,message", BAD, ids=[next(iter(b[0])) + str(i) for i, b in enumerate(BAD)])
def test_bad_arguments_are_refused_before_any_simulation(bad, kind, message, monkeypatch, tmp_path):
    sc = _scenario()
    kw = dict(scenario=sc, budget=_budget(sc), gains=["eta"], evaluations=50, inner_evaluations=8)
    kw.update(bad)
    calls = _counting(monkeypatch)
    with pytest.raises(kind, match=message):
        design(**kw)
    assert calls == []
    if "resume" not in bad:              # and no checkpoint folder is made for them
        with pytest.raises(kind, match=message):
            design(**kw, checkpoint=tmp_path / "cp")
        assert not (tmp_path / "cp").exists()


def test_restarts_share_the_archive_and_the_selection_chooses_the_lowest_worst_case():
    sc = _scenario()
    r = design(sc, _budget(sc), gains=["eta", "mu", "hold_decay"], evaluations=440, inner_evaluations=24,
               verify_evaluations=48, select_evaluations=40, restarts=3, seed=5)
    s = r.settings
    picks = s["selection"]
    assert s["restarts"] == 3 and s["refine"] is True
    assert [p["restart"] for p in picks] == [0, 1, 2, 3] and [p["seed"] for p in picks] == [5, 6, 7, 8]
    assert [p["refined"] for p in picks] == [False, False, False, True]
    # each pick: its worst over the final archive is at least what its own loop and its selection search found
    for p in picks:
        assert p["worst"] >= p["loop_worst"] - 1e-12 and p["worst"] >= p["selection_value"] - 1e-12
    within = [p for p in picks if p["within"]]
    best = min(within, key=lambda p: p["worst"])
    assert [p["chosen"] for p in picks] == [p is best for p in picks]
    assert r.gains == best["gains"] and r.design_value == best["worst"]
    # the chosen gains' values re-simulated on their own: without attack and under the scenario's own attack
    assert r.nominal == _value(_clean(r.gains))
    assert r.own == _value(sc.with_gains(r.gains))
    # the rounds and candidates of the four loops, in order, with the simulations counted over the loops
    assert 0 in {x["restart"] for x in r.rounds} <= {0, 1, 2, 3}     # a later loop may spend all on generations
    assert [x["evaluations"] for x in r.rounds] == sorted(x["evaluations"] for x in r.rounds)
    assert [p["restart"] for p in r.tradeoff] == sorted(p["restart"] for p in r.tradeoff)
    assert {p["restart"] for p in r.tradeoff} == {0, 1, 2, 3}
    assert s["spent"] <= 440 + 4 * 40 + 7 * s["archive"] and s["stopped"].count(",") == 3
    # the later loops begin with CMA-ES generations on the shared archive: no fresh search on the file's gains
    assert all(x["round"] >= 1 for x in r.rounds if x["restart"] > 0)
    assert [x["round"] for x in r.rounds if x["restart"] == 0][0] == 0
    # the refinement starts from one of the three loops' incumbents, and its limit is the file's gains' own
    first = [p for p in r.tradeoff if p["restart"] == 3][0]
    assert first["gains"] in [p["gains"] for p in picks[:3]]
    assert first["own"] <= s["own_limit"]
    for p in r.tradeoff:
        assert p["within"] == (p["own"] <= s["own_limit"])
