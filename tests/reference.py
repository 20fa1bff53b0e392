"""An independent, deliberately plain implementation of docs/algorithm.rst, written from the
page (loops over agents, numpy.linalg for norms), sharing no code with rmfac's kernel. It reads a
TOML-shaped scenario dict (Scenario.to_dict()) with the built-in paper plant / FDI / disturbance.

With the two remedies of the page's "Remedies" section, read from ``[controller]`` (absent: the
paper's scheme): ``hold_decay`` multiplies the held value of a jammed component at step 4,
``du_limit`` (a number or one per input component) clips the increment of step 8."""
import math

import numpy as np


def _fdi(k, y, T):
    y1, y2 = y
    s1c2 = math.sin(y1) * math.cos(y2)
    d1 = 0.5 * math.cos(5 * math.pi * k / T) * math.sin(y1) + 0.5 * math.cos(4 * math.pi * k / T) * s1c2
    d2 = 0.5 * math.cos(5 * math.pi * k / T) * math.cos(y1) + 0.5 * math.sin(2 * math.pi * k / T) * s1c2
    return np.array([d1, d2])


def _plant(y, u, w, d):
    y1, y2 = y
    n1 = y1 * u[0] / (1 + abs(y1) ** w[0]) + w[1] * u[0] + d[0]
    n2 = y2 * u[1] / (1 + abs(y1) ** w[2] + abs(y2) ** w[3]) + w[4] * u[1] + d[1]
    return np.array([n1, n2])


def run(sc):
    T = sc["steps"]
    A = np.array(sc["graph"]["adjacency"], dtype=float)
    g = np.array(sc["graph"]["pinning"], dtype=float)
    N = A.shape[0]
    n = m = 2
    W = np.array(sc["plant"]["weights"], dtype=float)
    y = np.array(sc["plant"]["initial_output"], dtype=float)
    c = sc["controller"]
    scheme = c["scheme"]
    eta, rho, lam, mu = c["eta"], c["rho"], c["lambda"], c["mu"]
    l1, l2, l3, l4, l5, l6, l7, l8 = c.get("l") or [0.0] * 8
    phi0 = np.array(c["phi0"], dtype=float)
    eps1, eps2 = c["eps1"], c["eps2"]
    hold_decay = c.get("hold_decay", 1.0)                              # 1: the paper's hold
    du_limit = np.broadcast_to(np.array(c.get("du_limit", math.inf), dtype=float), (m,))
    limited = bool(np.any(np.isfinite(du_limit)))                     # all inf: no limit

    def norm(P):
        return np.linalg.norm(P, "fro") if c["matrix_norm"] == "fro" else np.linalg.svd(P, compute_uv=False)[0]

    leader = sc.get("leader")
    dist = sc["disturbance"]
    fdi = sc["attack"]["fdi"]
    h = np.ones((T, N, n))
    for blk in sc["attack"]["dos"]:
        ags = range(N) if blk["agents"] == "all" else blk["agents"]
        cps = range(n) if blk["components"] == "all" else blk["components"]
        for a0, b0 in blk["intervals"]:
            for k in range(a0, min(b0, T)):
                for i in ags:
                    for q in cps:
                        h[k, i, q] = 0.0
    u = np.array(c["u_init"], dtype=float)
    du = np.zeros((N, m))
    phi = np.array([phi0.copy() for _ in range(N)])
    chi_prev = np.zeros((N, n))
    chih, thh, dh, deh = (np.zeros((N, n)) for _ in range(4))
    out = {k: [] for k in ("y", "u", "xi", "xi_measured", "chi", "phi_hat", "reset", "chi_hat", "chi_tilde")}
    for k in range(T):
        if not np.all(np.abs(y) <= 1e6):         # diverged: stop (the engines hold NaN from here on)
            out["diverged_at"] = k
            break
        out["y"].append(y.copy())
        y0 = None
        if leader is not None:
            j = max(i for i, s in enumerate(leader["starts"]) if s <= k)
            y0 = np.array(leader["values"][j], dtype=float)
        yt = np.array([y[i] + (_fdi(k, y[i], fdi["period"]) if fdi["model"] == "paper" else 0.0) for i in range(N)])
        xi = np.zeros((N, n))
        xa = np.zeros((N, n))
        for i in range(N):
            for j in range(N):
                xi[i] += A[i, j] * (y[j] - y[i])
                xa[i] += A[i, j] * (yt[j] - yt[i])
            if y0 is not None:
                xi[i] += g[i] * (y0 - y[i])
                xa[i] += g[i] * (y0 - yt[i])
        d = np.zeros(n)
        if dist["model"] == "paper":
            w = 2 * math.pi * k / dist["period"]
            d = np.array([0.1 * math.cos(w), 0.1 * math.sin(w)])
        row = {key: [] for key in ("chi", "phi", "reset", "chih", "chit", "u")}
        y_next = np.zeros_like(y)
        for i in range(N):
            H = np.diag(h[k, i])
            # step 4: hold_decay * ((1 - h) * chi(k-1)), component-wise (the remedy's order of evaluation)
            chi = H @ xa[i] + (hold_decay * ((1.0 - h[k, i]) * chi_prev[i]) if scheme != "mfac" else 0.0)
            v = du[i]
            P = phi[i] + rho * np.outer(chi - chi_prev[i] - phi[i] @ v, v) / (lam + v @ v)
            flip = any(phi0[p, q] != 0 and np.sign(P[p, q]) != np.sign(phi0[p, q]) for p in range(n) for q in range(m))
            reset = norm(P) < eps1 or np.linalg.norm(v) < eps2 or flip
            if reset:
                P = phi0.copy()
            chit = chi - chih[i]
            if scheme == "resilient":
                bracket = chih[i] + l3 * chit + l1 * deh[i] + l2 * dh[i]
            else:
                bracket = chi
                chit = np.zeros(n)
            unew = u[i] - eta * P.T @ bracket / (mu + norm(P) ** 2)
            dunew = unew - u[i]
            if limited:                       # step 8's increment limit: clip, then u(k) = u(k-1) + du
                dunew = np.clip(dunew, -du_limit, du_limit)
                unew = u[i] + dunew
            row["chih"].append(chih[i].copy())
            if scheme == "resilient":
                p = P @ dunew + thh[i]
                chih[i], thh[i], dh[i], deh[i] = (chih[i] + p + l1 * deh[i] + l2 * dh[i] + l3 * chit,
                                                  thh[i] + l4 * dh[i] + l5 * deh[i] + l6 * chit,
                                                  dh[i] + l7 * p, deh[i] + l8 * p)
            u[i], du[i], phi[i], chi_prev[i] = unew, dunew, P, chi
            row["chi"].append(chi)
            row["phi"].append(P.copy())
            row["reset"].append(reset)
            row["chit"].append(chit)
            y_next[i] = _plant(y[i], unew, W[i], d)
        out["u"].append(u.copy())
        out["xi"].append(xi)
        out["xi_measured"].append(xa)
        out["chi"].append(np.array(row["chi"]))
        out["phi_hat"].append(np.array(row["phi"]))
        out["reset"].append(np.array(row["reset"]))
        out["chi_hat"].append(np.array(row["chih"]))
        out["chi_tilde"].append(np.array(row["chit"]))
        y = y_next
    else:
        out["y"].append(y.copy())
        out["diverged_at"] = None if np.all(np.abs(y) <= 1e6) else T
    div = out.pop("diverged_at")
    arrays = {k: np.array(v) for k, v in out.items()}
    arrays["diverged_at"] = div
    return arrays
