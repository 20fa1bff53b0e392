"""The figures and the text of the attack report (rmfac.analysis.report.attack) follow the conventions of
rmfac.plot.figures: agents 1..N and components 1..n, DoS shaded on every time plot, legends to the right
of the axes, a log axis where the values span decades, one colour and line style per scheme."""
import dataclasses
import os
import re

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from rmfac.analysis.attack.budget import AttackBudget
from rmfac.analysis.attack.search import OPTIMIZERS
from rmfac.analysis.attack.study import StudySettings, run_study
from rmfac.analysis.report import attack as attack_report

import rmfac
from rmfac.plot import figures as plotting

STEPS = 200  # the paper's first DoS interval [150, 190) is inside, so the budget has DoS and FDI
SCHEMES = ("resilient", "dos-compensation", "mfac")


@pytest.fixture(scope="module")
def study():
    sc = rmfac.paper_scenario("leader-follower", steps=STEPS)
    budget = AttackBudget.of(sc, tau_d=100, t_a=10)
    return run_study(sc, budget, StudySettings(evaluations=32, optimizer="cmaes", seed=1, schemes=SCHEMES,
                                               robustness=[0.0, 1.0], baseline=False))


@pytest.fixture(scope="module")
def figures(study):
    return {"schedule": attack_report.schedule_figure(study), "xi": attack_report.xi_figure(study),
            "y": attack_report.y_figure(study), "convergence": attack_report.convergence_figure(study),
            "robustness": attack_report.robustness_figure(study)}


def _labels(ax):
    return [a.get_label() for a in ax.get_lines() + ax.patches if not a.get_label().startswith("_")]


def _dos_bands(ax):
    """The x spans of the DoS bands (axvspan rectangles in the DoS colour) of ``ax``."""
    red = to_rgba(plotting.DOS_COLOR)[:3]
    return sorted((round(p.get_x()), round(p.get_x() + p.get_width())) for p in ax.patches
                  if tuple(p.get_facecolor()[:3]) == red)


def _time_axes(fig):
    return [ax for ax in fig.axes if ax.get_lines() and not ax.get_images()]


def _texts(fig):
    """Every text of ``fig``: titles, axis labels, tick labels, legend entries."""
    fig.draw_without_rendering()
    out = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]
    return [t for t in out if t]


def _run_of(study, ax):
    """The run an axes of trajectories_xi / trajectories_y shows (by its title, or the row above's)."""
    return study.own_run if ax in _own_axes(ax.figure) else study.worst_run


def _own_axes(fig):
    axes = fig.axes
    first_worst = next(j for j, ax in enumerate(axes) if "worst attack" in ax.get_title())
    return axes[:first_worst]


def test_dos_is_shaded_on_every_time_plot(study, figures):
    own = plotting.jammed_intervals(plotting.dos_jammed(study.own_run))
    worst = plotting.jammed_intervals(plotting.dos_jammed(study.worst_run))
    assert own and worst                                   # the test's study has DoS in both runs
    sched = _time_axes(figures["schedule"])
    assert len(sched) == study.scenario.n                  # one FDI panel per component
    for ax in sched:
        assert _dos_bands(ax) == worst, ax.get_ylabel()
        assert any(lab.startswith("DoS active") for lab in _labels(ax))
    for name in ("xi", "y"):
        axes = _time_axes(figures[name])
        assert len(_own_axes(figures[name])) == len(axes) // 2
        for ax in axes:
            want = own if _run_of(study, ax) is study.own_run else worst
            assert _dos_bands(ax) == want, (name, ax.get_ylabel())
            assert any(lab.startswith("DoS active") for lab in _labels(ax)), name


def test_every_legend_is_outside_the_axes(figures):
    for name, fig in figures.items():
        fig.draw_without_rendering()
        for ax in fig.axes:
            leg = ax.get_legend()
            assert leg is not None, (name, ax.get_ylabel())
            assert leg.get_window_extent().x0 >= ax.get_window_extent().x1, (name, ax.get_ylabel())
            if not ax.get_images():
                assert sorted(t.get_text() for t in leg.get_texts()) == sorted(_labels(ax)), (name, ax.get_ylabel())


def test_nothing_is_clipped(figures):
    """Every legend, label and title lies inside the figure."""
    for name, fig in figures.items():
        fig.draw_without_rendering()
        box = fig.bbox
        for ax in fig.axes:
            for art in [ax.get_legend(), ax.yaxis.label, ax.xaxis.label, ax.title]:
                if art is None or (hasattr(art, "get_text") and not art.get_text()):
                    continue
                e = art.get_window_extent()
                assert e.x0 >= box.x0 - 1 and e.x1 <= box.x1 + 1 and e.y0 >= box.y0 - 1 and e.y1 <= box.y1 + 1, \
                    (name, art)


def test_agents_and_components_are_numbered_from_one(study, figures):
    N, n = study.scenario.n_agents, study.scenario.n
    want = [f"agent {i}" for i in range(1, N + 1)]
    for name in ("schedule", "xi", "y"):
        for ax in _time_axes(figures[name]):
            assert [lab for lab in _labels(ax) if lab.startswith("agent")] == want, (name, ax.get_ylabel())
    image = figures["schedule"].axes[0]
    assert image.get_images()
    ticks = [t.get_text() for t in image.get_yticklabels()]
    assert ticks == [f"{i},{c}" for i in range(1, N + 1) for c in range(1, n + 1)]
    fdi = [ax.get_ylabel() for ax in _time_axes(figures["schedule"])]
    assert [lab.split("\n")[-1] for lab in fdi] == [f"delta_i,{c}(k)" for c in range(1, n + 1)]
    ylabels = [ax.get_ylabel() for ax in figures["y"].axes]
    assert ylabels == [f"output y_i,{c}" for c in range(1, n + 1)] * 2
    for name, fig in figures.items():
        text = " ".join(_texts(fig))
        assert not re.search(r"agent 0\b", text) and "[0]" not in text and "0,0" not in text, name


def test_the_spelling_is_neighbourhood(figures):
    assert "neighbourhood" in figures["xi"].get_suptitle() and "neighborhood" not in figures["xi"].get_suptitle()


def test_output_panels_have_their_own_y_axis(study, figures):
    axes = figures["y"].axes
    for ax in axes:
        assert ax.get_shared_y_axes().get_siblings(ax) == [ax]
    # each panel is scaled to its own run: the own attack's outputs fill its panel
    n = study.scenario.n
    for c in range(n):
        y = np.asarray(study.own_run.arrays["y"], float)[:, :, c]
        y0 = np.asarray(study.own_run.arrays["y0"], float)[:, c]
        lo, hi = min(np.nanmin(y), y0.min()), max(np.nanmax(y), y0.max())
        a, b = axes[c].get_ylim()
        assert b - a <= 1.3 * (hi - lo)


def test_convergence_curves_are_distinguishable(study, figures):
    ax = figures["convergence"].axes[0]
    curves = [line for line in ax.get_lines()
              if not line.get_label().startswith(("_", "scenario's own attack", "constant-bias baseline"))]
    pairs = [(s, opt) for s in SCHEMES for opt in study.schemes[s].history]
    assert ("resilient", "cmaes") in pairs and ("resilient", "random") in pairs and len(curves) == len(pairs)
    styles = set()
    for line, (s, opt) in zip(curves, pairs):
        st = plotting.SCHEME_STYLE[s]
        assert line.get_color() == st["color"] and line.get_linestyle() == st["ls"], line.get_label()
        assert line.get_marker() == attack_report.OPTIMIZER_MARKER[opt]["marker"], line.get_label()
        assert s in line.get_label() and OPTIMIZERS[opt] in line.get_label()
        styles.add((line.get_color(), line.get_linestyle(), line.get_marker()))
    assert len(styles) == len(pairs)
    assert len({m["marker"] for m in attack_report.OPTIMIZER_MARKER.values()}) == len(attack_report.OPTIMIZER_MARKER)


def _with_curve(study, values):
    rc = dataclasses.replace(study.robustness, sizes=[0.0, 0.5, 1.0], values=values)
    return dataclasses.replace(study, robustness=rc)


def test_robustness_styles_and_log_axis(study):
    spans = {"resilient": [0.13, 29.4, 50.6], "dos-compensation": [0.13, 28.6, 72.6], "mfac": [0.2, 2.6, 5.1]}
    fig = attack_report.robustness_figure(_with_curve(study, spans))
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"                        # 0.13 .. 72.6: almost 3 decades
    lines = {line.get_label(): line for line in ax.get_lines()}
    styles = set()
    for s in SCHEMES:
        st = plotting.SCHEME_STYLE[s]
        line = lines[s]
        assert line.get_color() == st["color"] and line.get_linestyle() == st["ls"]
        assert line.get_marker() == attack_report.SCHEME_MARKER[s]["marker"]
        styles.add((line.get_color(), line.get_linestyle()))
    assert len(styles) == len(SCHEMES)
    assert len({m["marker"] for m in attack_report.SCHEME_MARKER.values()}) == len(SCHEMES)
    flat = {"resilient": [1.0, 1.5, 2.0], "dos-compensation": [1.0, 2.0, 3.0], "mfac": [1.2, 1.3, 1.4]}
    assert attack_report.robustness_figure(_with_curve(study, flat)).axes[0].get_yscale() == "linear"
    diverged = dict(spans, mfac=[0.2, np.inf, np.inf])
    fig = attack_report.robustness_figure(_with_curve(study, diverged))
    assert "mfac: diverged" in _labels(fig.axes[0])


def test_report_text_numbers_agents_from_one(study, tmp_path):
    study.write(tmp_path / "att")
    md = (tmp_path / "att" / "report.md").read_text()
    page = (tmp_path / "att" / "index.html").read_text()
    N = study.scenario.n_agents
    touched = study.main.budget_check["agents_touched"]
    assert touched == list(range(N))                       # the result.json keeps the 0-based indices
    for text in (md, page):
        assert f"agents touched: 1-{N} (file indices 0-{N - 1})" in text
        assert not re.search(r"agents? touched: \[?0\b", text) and "[0, 1" not in text
        assert not re.search(r"\bagent 0\b", text)
    # the files keep their 0-based contract: worst.toml is the study's scenario file, unchanged
    assert (tmp_path / "att" / "worst.toml").read_text() == study.main.toml
    assert "agents = [0]" in study.main.toml and f"agents = [{N - 1}]" in study.main.toml


def test_describe_budget_numbers_agents_from_one():
    b = AttackBudget(dos=[{"kappa": 1, "agents": [0, 2], "components": [1]}], fdi_amplitude=0.5, fdi_agents=[0])
    text = attack_report.describe_budget(b)
    assert text[0].startswith("DoS on agents 1, 3 (file indices 0, 2), component 2 (file index 1): ")
    assert text[1].startswith("FDI on agent 1 (file index 0): ")
    assert attack_report.describe_budget(AttackBudget(fdi_amplitude=0.5))[1].startswith("FDI on all agents: ")


def test_schedule_of_a_larger_network_labels_agents(study, tmp_path):
    """Beyond MAX_CHANNEL_TICKS channels the DoS panel labels agents 1..N (not a thinned list of channels)."""
    here = os.path.dirname(os.path.abspath(__file__))
    text = open(os.path.join(here, "..", "benchmarks", "large_network.toml")).read()
    f = tmp_path / "n15.toml"
    f.write_text(text.replace("agents = 10000", "agents = 15").replace("steps = 1500", "steps = 60")
                 + '\n[[attack.dos]]\nintervals = [[10, 20]]\nagents = [0, 3]\n')
    run = rmfac.simulate(rmfac.load_scenario(str(f)))
    fig = attack_report.schedule_figure(dataclasses.replace(study, worst_run=run))
    ticks = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert ticks == [f"agent {i}" for i in range(1, 16)]
    for ax in _time_axes(fig):
        assert _dos_bands(ax) == [(10, 20)]
        assert [lab for lab in _labels(ax) if lab.startswith("agent")] == [f"agent {i}" for i in range(1, 16)]
