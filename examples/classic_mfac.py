r"""Textbook single-loop MFAC: CFDL, PFDL and FFDL on Hou and Jin's plant
=======================================================================

One agent (N = 1, adjacency ``[[0]]``, pinning ``[1]``) is the time-varying nonlinear benchmark of
Z. Hou and S. Jin, *Model Free Adaptive Control: Theory and Applications* (CRC Press, 2013),
``rmfac.model.plants.HouJinPlant`` (TOML ``model = "hou-jin-tv"``):

.. math::

    x_1(k+1) = x_2(k), \qquad
    x_2(k+1) = -\tfrac{1}{64}\bigl(1.7 \sin\tfrac{(k+1)\pi}{10}\, x_2(k)
               + (e^{-(k+1)} + 3)\, x_2(k)^3\bigr) + \tfrac{u(k)}{128}, \qquad
    y(k) = x_1(k).

The reference is :math:`r(k) = 0.5 \sin(k\pi/100) + 0.3 \cos(k\pi/50)`. The textbook law drives
y(k+1) towards r(k+1); in rmfac this is a one-agent scenario whose leader is y0(k) = r(k+1) (the
reference one step ahead), with scheme ``"mfac"`` and the output estimator (dy/du, Phi0 > 0; see
:doc:`/family`). The leader is passed as a (steps, 1) array; a callable ``lambda k: [r(k + 1)]``
works the same way.

Gains (rmfac letters; Hou and Jin write eta, mu for our rho, lambda and rho_j, lambda for our
eta_j, mu): rho = 0.1, lambda = 5, mu = 5e-6 for every form. The plant's input gain is 1/128, so
the pseudo-gradient is of order 1e-2: Phi0 = 0.05 in the block on du(k), and mu is small next to
``||Phi||^2``. PFDL uses Lu = 3 with eta = (0.9, 0.45, 0.45) and Phi0 = (0.05, 0.05, 0); FFDL uses
Ly = 1, Lu = 2 with eta = 0.9 for every j and Phi0 = (0, 0.05, 0).

The script prints, per form, the RMS of the tracking error e(k) = r(k) - y(k) over the last 20 %
of the steps (and rmfac's own metric, against the leader y0(k) = r(k+1)), and writes
``classic_mfac.png`` (reference and outputs, tracking errors, inputs) into the output folder.

Run it as a script::

    python examples/classic_mfac.py [OUT_DIR] [--out DIR] [--steps 1000] [--engine batch|control]
"""
import argparse
import os
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import rmfac  # noqa: E402
from rmfac.model.plants import HouJinPlant  # noqa: E402

#: shared gains (rmfac letters; see the module docstring for Hou and Jin's)
GAINS = {"rho": 0.1, "lambda": 5.0, "mu": 5e-6}
#: form -> (Ly, Lu, eta (one number or eta_1 .. eta_{Ly+Lu}), Phi0 (1 x (Ly + Lu)))
FORMS = {
    "cfdl": (0, 1, 0.9, [[0.05]]),
    "pfdl": (0, 3, [0.9, 0.45, 0.45], [[0.05, 0.05, 0.0]]),
    "ffdl": (1, 2, 0.9, [[0.0, 0.05, 0.0]]),
}
TAIL = 0.2


def reference(k):
    """r(k) = 0.5 sin(k pi/100) + 0.3 cos(k pi/50) (works on arrays)."""
    k = np.asarray(k, dtype=float)
    return 0.5 * np.sin(k * np.pi / 100) + 0.3 * np.cos(k * np.pi / 50)


def scenario(form, steps=1000):
    """The one-agent scenario of ``form`` ("cfdl", "pfdl" or "ffdl") over ``steps`` steps."""
    Ly, Lu, eta, phi0 = FORMS[form]
    ctrl = rmfac.Controller(scheme="mfac", estimator="output", form=form, Ly=Ly, Lu=Lu, eta=eta, phi0=phi0,
                            rho=GAINS["rho"], lam=GAINS["lambda"], mu=GAINS["mu"])
    leader = reference(np.arange(1, steps + 1))[:, None]          # y0(k) = r(k+1), shape (steps, 1)
    return rmfac.Scenario(steps=steps, graph=rmfac.Graph([[0.0]], pinning=[1.0]), plant=HouJinPlant(n_agents=1),
                          initial_output=[[0.0]], controller=ctrl, leader=leader)


class FormRun(NamedTuple):
    rms_error: float     # RMS of r(k) - y(k) over the last 20 % of k = 0..T
    rms_leader: float    # rmfac's tail_rms_tracking: ||y(k) - y0(k)||, y0(k) = r(k+1)
    result: rmfac.Result


def run(form, steps=1000, engine="batch"):
    res = rmfac.simulate(scenario(form, steps), engine=engine)
    e = reference(np.arange(steps + 1)) - res.y[:, 0, 0]
    k0 = int(np.floor((steps + 1) * (1 - TAIL)))
    return FormRun(float(np.sqrt(np.mean(e[k0:] ** 2))), float(res.metrics["tail_rms_tracking"]), res)


def figure(runs, path):
    steps = next(iter(runs.values())).result.steps
    k = np.arange(steps + 1)
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    ax[0].plot(k, reference(k), color="k", lw=2.5, alpha=0.35, label="reference r(k)")
    for form, fr in runs.items():
        y = fr.result.y[:, 0, 0]
        ax[0].plot(k, y, lw=1, label=f"y(k), {form.upper()}")
        ax[1].plot(k, reference(k) - y, lw=1, label=f"{form.upper()} (tail RMS {fr.rms_error:.2g})")
        ax[2].plot(np.arange(steps), fr.result.u[:, 0, 0], lw=1, label=form.upper())
    lim = 4 * max(fr.rms_error for fr in runs.values()) + 0.02
    ax[1].set_ylim(-lim, lim)
    ax[0].set_ylabel("output")
    ax[1].set_ylabel("e(k) = r(k) - y(k)")
    ax[2].set_ylabel("input u(k)")
    ax[2].set_xlabel("step k")
    ax[0].set_title("MFAC on Hou and Jin's time-varying plant (output estimator)")
    ax[0].set_ylim(-1.25, 0.65)
    ax[0].legend(loc="lower center", ncol=4, fontsize=8)
    for a in ax[1:]:
        a.legend(loc="upper right", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(steps=1000, out=".", engine="batch"):
    """Run the three forms, print their tail RMS errors, write ``OUT/classic_mfac.png``;
    returns ``{form: FormRun}``."""
    os.makedirs(out, exist_ok=True)
    runs = {form: run(form, steps, engine) for form in FORMS}
    print(f"Hou-Jin plant, r(k) = 0.5 sin(k pi/100) + 0.3 cos(k pi/50), {steps} steps, tail = last {TAIL:.0%}")
    print(f"{'form':<6} {'Ly':>2} {'Lu':>2}  {'RMS r - y':>10}  {'RMS y - y0':>10}  resets")
    for form, fr in runs.items():
        Ly, Lu = FORMS[form][:2]
        print(f"{form.upper():<6} {Ly:>2} {Lu:>2}  {fr.rms_error:>10.4f}  {fr.rms_leader:>10.4f}  "
              f"{int(fr.result.reset.sum()):>6}")
    path = figure(runs, os.path.join(out, "classic_mfac.png"))
    print(f"figure: {path}")
    return runs


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("dir", nargs="?", default=None, help="output folder (same as --out)")
    ap.add_argument("--out", default=None, help="output folder (default: the current folder)")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--engine", choices=("batch", "control"), default="batch")
    a = ap.parse_args()
    main(a.steps, a.out or a.dir or ".", a.engine)
