"""Figures of a result (matplotlib, Agg-safe; nothing is shown)."""
from __future__ import annotations

import numpy as np


def _figure(rows, cols=1, height=2.6):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, height * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True)
    return fig, axes[:, 0] if cols == 1 else axes


def result_figures(res, title=None):
    T, N, n = res.xi.shape
    k = np.arange(T)
    scheme = res.meta["scenario"]["controller"]["scheme"]
    head = title or f"{scheme}"
    figs = {}

    fig, ax = _figure(n)
    for c in range(n):
        for i in range(N):
            ax[c].plot(np.arange(T + 1), res.y[:, i, c], lw=1, label=f"agent {i}")
        if not res.leaderless:
            ax[c].plot(k, res.y0[:, c], "k--", lw=1.5, label="leader y0")
        ax[c].set_ylabel(f"y[{c}]")
        ax[c].grid(alpha=0.3)
    ax[0].legend(ncol=min(N + 1, 7), fontsize=7, loc="best")
    ax[-1].set_xlabel("step k")
    fig.suptitle(f"{head}: outputs" + ("" if res.leaderless else " against the leader"))
    figs["outputs"] = fig

    fig, ax = _figure(2)
    for i in range(N):
        ax[0].plot(k, np.linalg.norm(res.xi[:, i], axis=-1), lw=1, label=f"agent {i}")
        ax[1].plot(k, np.linalg.norm(res.xi_measured[:, i] - res.xi[:, i], axis=-1), lw=1)
    ax[0].set_ylabel("||xi_i|| (true)")
    ax[1].set_ylabel("||xa_i - xi_i||\n(FDI effect)")
    ax[0].legend(ncol=min(N, 6), fontsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    ax[-1].set_xlabel("step k")
    fig.suptitle(f"{head}: neighborhood errors")
    figs["errors"] = fig

    fig, ax = _figure(2)
    jam = 1 - res.dos.reshape(T, -1)
    ax[0].imshow(jam.T, aspect="auto", interpolation="nearest", cmap="Reds", vmin=0, vmax=1,
                 extent=(0, T, N * n - 0.5, -0.5))
    ax[0].set_ylabel("channel i*n+c\n(red = jammed)")
    for i in range(N):
        for c in range(n):
            ax[1].plot(k, res.xi_measured[:, i, c] - res.xi[:, i, c], lw=0.8)
    ax[1].set_ylabel("xa - xi")
    ax[1].grid(alpha=0.3)
    ax[-1].set_xlabel("step k")
    fig.suptitle(f"{head}: attack signals (DoS flags, FDI effect on the neighborhood error)")
    figs["attacks"] = fig

    if "chi_tilde" in res.arrays:
        fig, ax = _figure(n)
        for c in range(n):
            for i in range(N):
                ax[c].plot(k, res.chi_tilde[:, i, c], lw=1, label=f"agent {i}")
            ax[c].set_ylabel(f"chi-tilde[{c}]")
            ax[c].grid(alpha=0.3)
        ax[0].legend(ncol=min(N, 6), fontsize=7)
        ax[-1].set_xlabel("step k")
        fig.suptitle(f"{head}: observer estimation errors chi - chi-hat")
        figs["estimation"] = fig
    return figs
