"""Figures (rmfac.plot.figures), ``rmfac plot`` and the summary.md of ``rmfac reproduce``: DoS bands,
legends, agent numbering, scheme styles, log axes, and sentences computed from the runs."""
import os
import re

import numpy as np
import pytest

import rmfac
from rmfac.cli.commands import main
from rmfac.cli.reproduce import COINCIDE, _summary, run_all
from rmfac.kernel import SCHEMES
from rmfac.plot import figures as plotting

STEPS = 300
# DoS on some channels only, intervals that start at 0 and run to the end of the run
DOS = [rmfac.DosBlock([[0, 12], [60, 75]], agents=[1], components=[0]),
       rmfac.DosBlock([[140, 141], [250, STEPS]], agents=[0, 4])]


def _jammed_steps(dos):
    """Independently of rmfac.plot.figures: [start, end) runs of steps with some channel jammed (flag 0)."""
    out, start = [], None
    for k in range(dos.shape[0]):
        jam = any(dos[k, i, c] == 0 for i in range(dos.shape[1]) for c in range(dos.shape[2]))
        if jam and start is None:
            start = k
        if not jam and start is not None:
            out.append((start, k))
            start = None
    if start is not None:
        out.append((start, dos.shape[0]))
    return out


@pytest.fixture(scope="module")
def lf():
    """Leader-follower with FDI and a per-channel DoS, resilient scheme."""
    return rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=STEPS).replace(dos=DOS))


@pytest.fixture(scope="module")
def schemes(lf):
    sc = rmfac.paper_scenario("leader-follower", steps=STEPS).replace(dos=DOS)
    return {sch: rmfac.simulate(sc.replace_controller(scheme=sch)) for sch in SCHEMES}


@pytest.fixture(scope="module")
def paper_runs():
    return run_all(STEPS)


@pytest.fixture(scope="module")
def summary(paper_runs):
    return "\n".join(_summary(paper_runs, STEPS, "batch"))


def _all_figures(res, runs):
    figs = dict(res.plot())
    figs["schemes"] = plotting.scheme_figure(runs, "schemes")
    return figs


def _time_axes(fig):
    """The axes with curves over k (not the DoS image panel)."""
    return [ax for ax in fig.axes if ax.get_lines() and not ax.get_images()]


def _labelled(ax):
    return [a.get_label() for a in ax.get_lines() + ax.patches if not a.get_label().startswith("_")]


def _bands(ax):
    """The x spans of the shaded bands (axvspan rectangles) of ``ax``, adjacent ones merged."""
    spans = sorted((round(p.get_x()), round(p.get_x() + p.get_width())) for p in ax.patches)
    merged = []
    for a, b in spans:
        if merged and a == merged[-1][1]:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return merged


# ------------------------------------------------------------------ the pieces
def test_jammed_intervals():
    assert plotting.jammed_intervals([]) == []
    assert plotting.jammed_intervals([1, 1, 0, 1]) == [(0, 2), (3, 4)]
    assert plotting.jammed_intervals(np.zeros(5)) == []
    rng = np.random.default_rng(3)
    dos = (rng.random((200, 2, 2)) > 0.1).astype(float)
    assert plotting.jammed_intervals(plotting.dos_jammed(rmfac.Result({"dos": dos}, {}))) == _jammed_steps(dos)


def test_choose_scale():
    assert plotting.choose_scale([1.0, 2.0, 3.0]) == "linear"
    assert plotting.choose_scale(np.zeros(10)) == "linear"                  # flat
    assert plotting.choose_scale([0.2, 0.36]) == "linear"                    # 0.26 decades
    assert plotting.choose_scale([0.0, 0.1, 3.1]) == "linear"                # 1.49 decades
    assert plotting.choose_scale([0.0, 0.1, 3.2, np.nan]) == "log"           # 1.505 decades
    assert plotting.choose_scale([1.0], [1e-6]) == "log"                     # over several arrays
    assert plotting.choose_scale([np.inf, -5.0, 2.0]) == "linear"            # only positive finite values count
    assert plotting.choose_scale([0.13, 72.0]) == "log"                      # 2.7 decades
    assert plotting.choose_scale([0.13, 72.0], decades=3) == "linear"        # a caller's own threshold


# ------------------------------------------------------------------ the figures
def test_dos_shading_equals_the_jammed_intervals(lf, schemes):
    want = _jammed_steps(lf.dos)
    assert len(want) == 4 and want[0][0] == 0 and want[-1][1] == STEPS       # the test's schedule
    for name, fig in _all_figures(lf, schemes).items():
        axes = _time_axes(fig)
        assert axes, name
        for ax in axes:
            assert _bands(ax) == want, (name, ax.get_ylabel())
            assert [lab for lab in _labelled(ax) if lab.startswith("DoS")] == [
                "DoS active (some channel jammed;\ndarker: a larger share jammed)"], (name, ax.get_ylabel())


def test_dos_shade_grows_with_the_share_of_channels_jammed(lf):
    N, n = lf.dos.shape[1:]
    share = [sum(lf.dos[k, i, c] == 0 for i in range(N) for c in range(n)) / (N * n) for k in range(lf.steps)]
    ax = lf.plot()["errors"].axes[0]
    seen = {}
    for p in ax.patches:
        a, b = round(p.get_x()), round(p.get_x() + p.get_width())
        s = {share[k] for k in range(a, b)}
        assert len(s) == 1 and s.pop() > 0, (a, b)          # one band: one share, never an unjammed step
        seen.setdefault(share[a], set()).add(round(p.get_alpha(), 12))
    assert len(seen) == 2 and all(len(al) == 1 for al in seen.values())       # the test's DoS: 1 and 4 of 12
    alphas = [seen[s].pop() for s in sorted(seen)]
    assert alphas == sorted(alphas) and len(set(alphas)) == len(alphas)         # darker with a larger share


def test_every_channel_band_label_and_no_band_without_dos():
    full = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=STEPS))
    assert plotting.dos_band_label(full) == "DoS active (every channel jammed)"
    clean = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=STEPS, attacks="none"))
    for fig in clean.plot().values():
        for ax in _time_axes(fig):
            assert _bands(ax) == [] and not any(lab.startswith("DoS") for lab in _labelled(ax))


def test_every_axes_has_an_outside_legend_with_every_curve(lf, schemes):
    for name, fig in _all_figures(lf, schemes).items():
        fig.draw_without_rendering()
        for ax in fig.axes:
            leg = ax.get_legend()
            assert leg is not None, (name, ax.get_ylabel())
            texts = [t.get_text() for t in leg.get_texts()]
            if ax.get_images():
                assert texts == ["jammed (h = 0)", "received (h = 1)"]
            else:
                assert texts == _labelled(ax), (name, ax.get_ylabel())
                assert all(not line.get_label().startswith("_") for line in ax.get_lines()), name
            assert leg.get_window_extent().x0 >= ax.get_window_extent().x1, (name, ax.get_ylabel())   # outside
            assert ax.get_ylabel(), name                                                               # named


def test_agents_are_numbered_from_one(lf):
    N = lf.xi.shape[1]
    want = [f"agent {i}" for i in range(1, N + 1)]
    figs = lf.plot()
    for name, fig in figs.items():
        for ax in _time_axes(fig):
            agents = [lab for lab in _labelled(ax) if lab.startswith("agent")]
            assert agents == want, (name, ax.get_ylabel())
    image = figs["attacks"].axes[0]
    n = lf.delta.shape[2]
    rows = [f"agent {i}, 1" if c == 1 else str(c) for i in range(1, N + 1) for c in range(1, n + 1)]
    assert image.get_images() and [t.get_text() for t in image.get_yticklabels()] == rows
    text = " ".join(t.get_text() for f in figs.values() for ax in f.axes for t in ax.get_legend().get_texts())
    assert "agent 0" not in text and "y0,1" in text and "y[0]" not in " ".join(
        ax.get_ylabel() for f in figs.values() for ax in f.axes)


def test_the_fdi_signal_is_plotted(lf):
    fig = lf.plot()["attacks"]
    n = lf.delta.shape[2]
    panels = [ax for ax in fig.axes if "delta_i" in ax.get_ylabel()]
    assert len(panels) == n
    for c, ax in enumerate(panels):
        for i, line in enumerate(ax.get_lines()):
            np.testing.assert_array_equal(line.get_ydata(), lf.delta[:, i, c])


def test_scheme_styles_are_distinct_and_used(schemes):
    style = plotting.SCHEME_STYLE
    assert set(style) == set(SCHEMES)
    for key in ("color", "ls"):
        assert len({s[key] for s in style.values()}) == len(SCHEMES), key
    fig = plotting.scheme_figure(schemes, "t")
    for ax in fig.axes:
        lines = {line.get_label(): line for line in ax.get_lines()}
        for st in style.values():
            line = lines[st["label"]]
            assert line.get_color() == st["color"] and line.get_linestyle() == st["ls"]
        # the wide solid line lies below the thinner dashed and dotted ones, so coinciding curves stay visible
        solid = lines[style["resilient"]["label"]]
        for sch in ("dos-compensation", "mfac"):
            assert lines[style[sch]["label"]].get_zorder() > solid.get_zorder()
            assert lines[style[sch]["label"]].get_linewidth() < solid.get_linewidth()


def test_log_axes_where_the_data_span_decades():
    clean = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=STEPS, attacks="none"))
    errors = clean.plot()["errors"]
    xi_ax, fdi_ax = errors.axes
    xi = np.linalg.norm(clean.xi, axis=-1)
    assert xi.max() / xi[xi > 0].min() > 1e3 and xi_ax.get_yscale() == "log"
    assert np.all(clean.xi_measured == clean.xi) and fdi_ax.get_yscale() == "linear"     # no FDI: flat zero
    for ax in clean.plot()["outputs"].axes:
        assert ax.get_yscale() == "linear"
    errors.draw_without_rendering()
    lo, hi = xi_ax.get_ylim()
    ticks = [t for t in xi_ax.get_yticks() if lo <= t <= hi]
    assert 3 <= len(ticks) <= 8                                          # readable: a few decade ticks
    assert all(np.isclose(np.log10(t), round(np.log10(t))) for t in ticks)
    assert all("10^" in t.get_text() for t in xi_ax.get_yticklabels() if t.get_text())


def test_scheme_comparison_panels_share_the_kind_of_axis(schemes):
    fig = plotting.scheme_figure(schemes, "t")
    xi = [np.linalg.norm(r.xi, axis=-1).max(axis=1) for r in schemes.values()]
    te = [r.tracking_error().max(axis=1) for r in schemes.values()]
    v = np.concatenate(xi + te)
    v = v[np.isfinite(v) & (v > 0)]
    want = "log" if v.max() / v.min() > 10 ** plotting.DECADES else "linear"
    assert [ax.get_yscale() for ax in fig.axes] == [want, want]


def test_symlog_when_one_agents_signal_dwarfs_the_others():
    from matplotlib.figure import Figure

    k = np.arange(200)
    big, small = 8.0 * np.sin(k / 9.0), 0.04 * np.sin(k / 5.0)
    ax = Figure().subplots()
    assert plotting.set_symlog(ax, np.stack([big, small, -small], axis=1))
    assert ax.get_yscale() == "symlog"
    assert np.isclose(ax.yaxis.get_transform().linthresh, np.abs(small).max())
    assert 0.0 in ax.get_yticks() and 1.0 in ax.get_yticks() and -1.0 in ax.get_yticks()
    labels = [ax.yaxis.get_major_formatter()(t, 0) for t in ax.get_yticks()]
    assert "0" in labels and "$10^{0}$" in labels and "$-10^{0}$" in labels
    ax = Figure().subplots()
    assert not plotting.set_symlog(ax, np.stack([big, -big / 3], axis=1)) and ax.get_yscale() == "linear"
    assert not plotting.set_symlog(ax, np.zeros((5, 2)))                      # no FDI: a flat zero


def test_estimation_figure_draws_the_injected_fdi_for_scale(lf):
    ax = lf.plot()["estimation"].axes[1]
    line = next(ln for ln in ax.get_lines() if ln.get_label().startswith("injected FDI"))
    want = [max(float(np.sqrt(sum(lf.delta[k, i, c] ** 2 for c in range(lf.delta.shape[2]))))
                for i in range(lf.delta.shape[1])) for k in range(lf.steps)]
    np.testing.assert_allclose(line.get_ydata(), want, rtol=1e-12, atol=0)


def test_a_log_axis_says_when_it_cuts_small_values():
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    plotting.set_scale(ax, [1.0, 1e-3, 1e-20])
    assert ax.get_ylim()[0] > 1e-20
    assert any("not drawn" in t.get_text() for t in ax.texts)
    ax = Figure().subplots()
    plotting.set_scale(ax, [1.0, 1e-3, 1e-9])
    assert ax.get_yscale() == "log" and not ax.texts


def test_default_title_names_the_scenario_file(lf):
    assert lf.plot()["outputs"].get_suptitle().startswith("resilient: outputs")     # no file: the scheme
    res = rmfac.Result(lf.arrays, dict(lf.meta, source="some/dir/my_case.toml"))
    assert res.plot()["outputs"].get_suptitle().startswith("my_case, resilient: outputs")


# ------------------------------------------------------------------ rmfac plot
def test_plot_command_writes_the_figures(tmp_path, capsys, lf):
    f = tmp_path / "lf.npz"
    lf.save(f)
    out = tmp_path / "figs"
    assert main(["plot", str(f), "--out", str(out)]) == 0
    names = ["outputs.png", "errors.png", "attacks.png", "estimation.png"]
    assert sorted(os.listdir(out)) == sorted(names)
    for name in names:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert capsys.readouterr().out.split() == [str(out / n) for n in names]
    # a baseline has no observers: no estimation figure; an existing folder is reused
    mf = rmfac.simulate(rmfac.paper_scenario("leaderless", scheme="mfac", steps=40))
    mf.save(tmp_path / "mf.npz")
    assert main(["plot", str(tmp_path / "mf.npz"), "--out", str(tmp_path / "mf")]) == 0
    assert sorted(os.listdir(tmp_path / "mf")) == sorted(names[:3])


@pytest.mark.parametrize("case", ["missing", "text", "npy", "no-meta", "no-arrays", "truncated", "out-parent",
                                  "out-file"])
def test_plot_command_refuses_bad_input_with_one_line(tmp_path, capsys, lf, case):
    f, out = tmp_path / "r.npz", tmp_path / "figs"
    if case == "text":
        f.write_text("not a result\n")
    elif case == "npy":
        np.save(tmp_path / "r.npy", np.zeros(3))
        f = tmp_path / "r.npy"
    elif case == "no-meta":
        np.savez(f, y=np.zeros(3))
    elif case == "no-arrays":
        np.savez(f, meta=np.array('{"scenario": {"controller": {"scheme": "mfac"}}}'), y=np.zeros(3))
    elif case in ("truncated", "out-parent", "out-file"):
        lf.save(f)
        if case == "truncated":
            f.write_bytes(f.read_bytes()[:3000])
        if case == "out-parent":
            out = tmp_path / "no" / "figs"
        if case == "out-file":
            out = tmp_path / "r.npz"
    before = sorted(os.listdir(tmp_path))
    assert main(["plot", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("rmfac: error: "), err
    assert (str(out) if case.startswith("out") else str(f)) in err
    assert sorted(os.listdir(tmp_path)) == before                                 # nothing written


def test_plot_help_shows_defaults():
    import argparse

    from rmfac.cli.commands import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    text = " ".join(sub.choices["plot"].format_help().split())
    assert "(default: 110)" in text and "--out DIR" in text
    assert "default: the scenario file's name and the scheme" in text


def test_compare_schemes_writes_the_comparison(tmp_path):
    from rmfac.cli.reproduce import compare_schemes

    compare_schemes(rmfac.paper_scenario("leaderless", steps=40), out=str(tmp_path), log=None)
    files = set(os.listdir(tmp_path))
    assert "schemes.png" in files and {f"{s}_outputs.png" for s in SCHEMES} <= files


# ------------------------------------------------------------------ summary.md
def _section(summary, title):
    return summary.split(title, 1)[1].split("\n#", 1)[0]


def test_summary_lists_the_dos_intervals_of_the_runs(paper_runs, summary):
    part = _section(summary, "## DoS intervals inside the run")
    for s in ("leaderless", "leader-follower"):
        iv = _jammed_steps(paper_runs[(s, "resilient", "fdi+dos")].dos)
        assert iv == [(150, 190)]                                      # 300 steps: only the first paper interval
        line = next(x for x in part.splitlines() if x.startswith(f"- {s}:"))
        assert line.endswith(", ".join(f"{a}-{b - 1}" for a, b in iv) + ".")
    assert "420" not in part


def test_summary_dos_intervals_of_another_schedule():
    sc = rmfac.paper_scenario("leader-follower", steps=STEPS)
    runs = {("leader-follower", sch, a): rmfac.simulate((sc.replace(dos=[rmfac.DosBlock([[30, 45], [100, 101]])])
                                                         if a == "fdi+dos" else sc.replace(dos=[], fdi=None))
                                                        .replace_controller(scheme=sch))
            for sch in SCHEMES for a in ("none", "fdi+dos")}
    text = "\n".join(_summary(runs, STEPS, "batch"))
    iv = _jammed_steps(runs[("leader-follower", "resilient", "fdi+dos")].dos)
    assert iv == [(30, 45), (100, 101)]
    assert "- leader-follower: every agent and component jammed in steps 30-44, 100." in text
    assert "150-189" not in text


def _rel(ma, mb):
    keys = ("tail_max_xi", "tail_rms_xi", "tail_max_tracking", "tail_rms_tracking")
    return max(abs(ma[k] - mb[k]) / max(abs(ma[k]), abs(mb[k])) for k in keys)


def test_summary_says_coincide_only_when_the_figures_coincide(paper_runs, summary):
    seen = set()
    for s in ("leaderless", "leader-follower"):
        for a in ("none", "fdi+dos"):
            for x, y in (("resilient", "dos-compensation"), ("dos-compensation", "mfac")):
                d = _rel(paper_runs[(s, x, a)].metrics, paper_runs[(s, y, a)].metrics)
                line = next(t for t in summary.splitlines() if t.startswith(f"- {s}, attacks = {a}: `{x}` and `{y}` "))
                same = d < COINCIDE
                assert (f"`{x}` and `{y}` coincide" in line) == same, line
                assert (f"`{x}` and `{y}` differ" in line) == (not same), line
                if x == "resilient":
                    assert ("in effect, the DoS-compensation law" in line) == same, line
                seen.add((x, same))
    # both verdicts occur for the resilient / dos-compensation pair (leaderless clean: they coincide;
    # leader-follower clean: the observers make a difference of several %)
    assert ("resilient", True) in seen and ("resilient", False) in seen
    lead = next(t for t in summary.splitlines() if t.startswith("- leader-follower, attacks = none: `dos-comp"))
    assert "no channel is jammed in this run" in lead


def test_summary_explains_where_the_fdi_effect_cancels(paper_runs, summary):
    part = _section(summary, "### Where the FDI effect cancels")
    k0 = int(STEPS * 0.8)
    for s in ("leaderless", "leader-follower"):
        r = paper_runs[(s, "resilient", "fdi+dos")]
        effect = np.linalg.norm(r.xi_measured - r.xi, axis=-1)[k0:].mean(axis=0)
        injected = np.linalg.norm(r.delta, axis=-1)[k0:].mean(axis=0)
        cancels = effect < 0.1 * injected
        line = next(t for t in part.splitlines() if t.startswith(f"- {s} "))
        if cancels.all():
            assert "cancels for every agent" in line and "same offset" in line
        else:
            pinned = [i + 1 for i in np.flatnonzero(~cancels)]
            assert f"does not cancel for the pinned agents {', '.join(map(str, pinned))}" in line, line
    assert s == "leader-follower" and not cancels.all()


def test_summary_explains_resets_and_missing_settling_steps(paper_runs, summary):
    resets = _section(summary, "### What the reset count means")
    k0 = int(STEPS * 0.8)
    runs = [paper_runs[("leaderless", sch, a)] for sch in SCHEMES for a in ("none", "fdi+dos")]
    counts = [int(r.reset.sum()) for r in runs]
    T, N = runs[0].reset.shape
    assert all(r.reset[k0:].mean() > 0.9 for r in runs)                 # the leaderless tail: resets everywhere
    line = next(t for t in resets.splitlines() if t.startswith("- leaderless:"))
    assert re.search(rf"\b{min(counts)} to {max(counts)} resets in {T * N} agent-steps", line), line
    assert "reset almost every step" in line and "sits at its reset value" in line and "eps2" in line
    # leader-follower, clean: only the N resets at k = 0
    clean = paper_runs[("leader-follower", "resilient", "none")]
    assert clean.reset.sum() == clean.reset[0].sum() == 6
    assert "only the 6 resets at k = 0" in resets
    settling = _section(summary, "### Settling")
    for (s, sch, a), r in paper_runs.items():
        said = f"- {s}, `{sch}` ({a}): never settles within the tolerance 0.2" in settling
        assert said == (r.metrics["settling_step"] is None and r.diverged_at is None), (s, sch, a)
    assert "never settles" in settling


def test_no_agent_is_drawn_in_the_dos_colour(lf):
    from matplotlib.colors import to_rgb

    dos = to_rgb(plotting.DOS_COLOR)
    for N in (1, 6, 9, 10, 40):
        colours = [to_rgb(plotting.agent_color(i, N)) for i in range(N)]
        assert dos not in colours and len(set(colours)) == N
    for fig in lf.plot().values():
        for ax in fig.axes:
            assert all(to_rgb(ln.get_color()) != dos for ln in ax.get_lines() if ln.get_label().startswith("agent"))
