"""rmfac's blocks with plain python-control calls
===============================================

rmfac's closed loop and blocks with plain python-control calls: the closed loop of the paper's
leader-follower scenario (Section IV) with ``control.input_output_response`` and ``resp.plot()``, gains
given at simulation time (checked), one controller block around your own plant with
``control.feedback``, ``control.linearize`` of a block, and pickling (blocks, loops and scenarios go
to other processes). :doc:`/python-control` explains the blocks.

Run it as a script::

    python examples/python_control.py [--steps 300]
"""
import argparse
import pickle
import warnings

import control as ct
import numpy as np

import rmfac
from rmfac.sim.network import input_signals


def lag_update(t, x, u, params):
    """The user's plant y(k+1) = a y(k) + 0.5 u(k) (module level, so that it pickles)."""
    return params.get("a", 0.6) * x + 0.5 * u[:1]


def user_plant():
    return ct.nlsys(lag_update, None, inputs=["u[0]"], outputs=["y[0]"], states=["y[0]"], dt=True, name="plant",
                    params={"a": 0.6})


def main(argv=None):
    ap = argparse.ArgumentParser(description="rmfac from python-control")
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args(argv)
    out = {}

    # [closed-loop]
    sc = rmfac.paper_scenario("leader-follower", steps=args.steps)
    loop = rmfac.build_closed_loop(sc)
    t, U = input_signals(sc)                     # yref[c], d{i}[c], h{i}[c] by name
    resp = ct.input_output_response(loop, t, U, X0=loop.x0)
    print(loop.noutputs, "outputs:", loop.output_labels[:6], "...")
    y0 = resp.outputs[loop.find_outputs("y0")]
    print("agent 0 at the end:", np.round(y0[:, -1], 4))
    resp.plot(plot_inputs=False, overlay_signals=True)     # one panel: the 36 outputs
    out["y"] = np.asarray(resp.outputs)
    table = resp.to_pandas()                     # pandas: in the docs extra
    print(table[["time", "y0[0]", "y0[1]", "u0[0]"]].tail(3).to_string(index=False))
    # [/closed-loop]
    # [params]
    resp2 = ct.input_output_response(loop, t, U, X0=loop.x0, params={"eta": 0.2})
    print("eta = 0.2 moves y0 by", float(np.max(np.abs(resp2.outputs[0] - resp.outputs[0]))))
    for bad in ({"etaa": 0.2}, {"rho": 5}):
        try:
            ct.input_output_response(loop, t, U, X0=loop.x0, params=bad)
        except (TypeError, ValueError) as e:
            print(type(e).__name__ + ":", str(e)[:80])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ct.input_output_response(loop, t, U, X0=loop.x0, params={"rho": 1.5})
    print([str(w.message).split(": ", 1)[1] for w in caught])
    # [/params]
    # [own-plant]
    ctrl = rmfac.resilient_controller(1, 1, rmfac.Controller(scheme="mfac", eta=0.5, rho=0.5), outputs="u",
                                      name="ctrl")
    single = ct.feedback(user_plant() * ctrl, 1)
    x0 = np.concatenate([ctrl.x0, [0.0]])          # the series' states: the controller's, then the plant's
    r = np.ones(60)
    track = ct.input_output_response(single, np.arange(60), r, X0=x0, params={"a": 0.8, "eta": 0.4})
    print("y(k) for k = 55..59:", np.round(track.outputs[-5:], 4))
    out["track"] = np.asarray(track.outputs)
    # [/own-plant]
    # [linearize]
    xop = np.array([0.2, 0.05, -0.8, 0.3])         # u(k-1), du(k-1), phi(k), chi(k-1)
    lin = ct.linearize(ctrl, xop, [0.3])
    print("d u(k) / d chi(k) =", float(lin.D[0, 0]))
    # [/linearize]
    # [pickling]
    copy = pickle.loads(pickle.dumps(loop))
    again = ct.input_output_response(copy, t, U, X0=copy.x0)
    print("identical after pickling:", np.array_equal(again.outputs, resp.outputs))
    try:
        pickle.dumps(rmfac.SystemPlant(ct.nlsys(lambda t, x, u, p: x, None, inputs=["u[0]"], outputs=["y[0]"],
                                                states=["y[0]"], dt=True, name="mine"), n_agents=2))
    except pickle.PicklingError as e:
        print(str(e).replace(" <locals>.", " ").split("; ")[0])
    # [/pickling]
    return out


if __name__ == "__main__":
    main()
