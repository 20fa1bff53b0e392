"""An independent, deliberately plain implementation of docs/family.rst (the MFAC family:
CFDL, PFDL, FFDL with the textbook output estimator, and the paper's CFDL neighbourhood estimator),
with the signal path of docs/algorithm.rst steps 1-4 and its "mfac" / "dos-compensation"
baselines. Written from the page: loops over agents, explicit lists for H(k-1), Phi_j blocks by
slicing, numpy.linalg for norms. It shares no code with rmfac and knows nothing about plant models:
the plant is a plain Python function plant_step(k, i, y_i, u_i) -> y_i(k+1).

The remedies of docs/algorithm.rst ("Remedies") are arguments: ``hold_decay`` (the hold of
dos-compensation keeps hold_decay times the last value) and ``du_limit`` (a number or one per input
component: the increment of either estimator's law is clipped to it, u(k) = u(k-1) + du)."""
import numpy as np

SCHEMES = ("mfac", "dos-compensation")
ESTIMATORS = ("output", "neighborhood")
FORMS = ("cfdl", "pfdl", "ffdl")


def _check_orders(form, estimator, Ly, Lu):
    if form == "cfdl" and (Ly, Lu) != (0, 1):
        raise ValueError(f"cfdl means Ly = 0, Lu = 1, got Ly = {Ly}, Lu = {Lu}")
    if form == "pfdl" and not (Ly == 0 and Lu >= 1):
        raise ValueError(f"pfdl needs Ly = 0, Lu >= 1, got Ly = {Ly}, Lu = {Lu}")
    if form == "ffdl" and not (Ly >= 1 and Lu >= 1):
        raise ValueError(f"ffdl needs Ly >= 1, Lu >= 1, got Ly = {Ly}, Lu = {Lu}")
    if estimator == "neighborhood" and form != "cfdl":
        raise ValueError("the neighborhood estimator is CFDL only")


def run_family(*, steps, adjacency, pinning, y0, plant_step, y_init, dos_flags, fdi=None, scheme, estimator,
               form, Ly, Lu, eta, rho, lam, mu, phi0, eps1=1e-5, eps2=1e-5, matrix_norm="2", u_init,
               hold_decay=1.0, du_limit=float("inf")):
    """Simulate N agents for ``steps`` steps; see the module docstring.

    Returns a dict with y (T+1, N, n), u (T, N, m), chi, xi, xi_measured, delta (T, N, n),
    phi_hat (T, N, n, n Ly + m Lu) (after the reset), reset (T, N) and diverged_at (None or the
    first step k whose y(k) is non-finite or has |y| > 1e6; the arrays then stop before k)."""
    if scheme not in SCHEMES or estimator not in ESTIMATORS or form not in FORMS:
        raise ValueError(f"unknown scheme/estimator/form {scheme!r}, {estimator!r}, {form!r}")
    _check_orders(form, estimator, Ly, Lu)
    T = steps
    A = np.array(adjacency, dtype=float)
    g = np.array(pinning, dtype=float)
    N = A.shape[0]
    y = np.array(y_init, dtype=float)
    n = y.shape[1]
    u_prev = np.array(u_init, dtype=float)  # u(k-1), starts at u(-1) = u_init
    m = u_prev.shape[1]
    L = Ly + Lu
    eta = np.array([eta] * L if np.ndim(eta) == 0 else eta, dtype=float)
    assert eta.shape == (L,), f"eta: expected {L} numbers, got {eta}"
    phi0 = np.array(phi0, dtype=float)
    width = n * Ly + m * Lu
    assert phi0.shape == (n, width), f"phi0: expected shape {(n, width)}, got {phi0.shape}"
    h = np.array(dos_flags, dtype=float)
    assert h.shape == (T, N, n)
    du_limit = np.broadcast_to(np.array(du_limit, dtype=float), (m,))
    limited = bool(np.any(np.isfinite(du_limit)))

    def norm(P):
        if matrix_norm == "fro":
            return np.linalg.norm(P, "fro")
        return np.linalg.svd(P, compute_uv=False)[0]

    def block(P, j):
        """Phi_j (1-based): n x n for j <= Ly, n x m for j > Ly."""
        if j <= Ly:
            return P[:, (j - 1) * n:j * n]
        c = n * Ly + (j - Ly - 1) * m
        return P[:, c:c + m]

    P0 = block(phi0, Ly + 1)

    # per-agent histories indexed by step: dy[i][k] for k = 0.. (dy(0) = 0), du[i][k] for k = 0..
    dy_hist = [[] for _ in range(N)]
    du_hist = [[] for _ in range(N)]

    def dy(i, t):
        return dy_hist[i][t] if t >= 0 else np.zeros(n)

    def du(i, t):
        return du_hist[i][t] if t >= 0 else np.zeros(m)   # du(-1) = 0 and every increment before

    yt_prev = [None] * N
    chi_prev = np.zeros((N, n))                            # chi(-1) = 0
    phi = np.array([phi0.copy() for _ in range(N)])         # Phi(-1) = Phi0
    out = {k: [] for k in ("y", "u", "chi", "phi_hat", "reset", "delta", "xi", "xi_measured")}
    diverged_at = None
    for k in range(T):
        if not np.all(np.abs(y) <= 1e6):                     # also catches NaN
            diverged_at = k
            break
        out["y"].append(y.copy())
        # docs/algorithm.rst step 1: FDI on every agent's own measurement
        delta = np.zeros((N, n))
        for i in range(N):
            if fdi is not None:
                delta[i] = np.asarray(fdi(k, i, y[i].copy()), dtype=float).reshape(n)
        yt = y + delta
        # step 2: true and measured neighbourhood errors
        xi = np.zeros((N, n))
        xa = np.zeros((N, n))
        for i in range(N):
            for j in range(N):
                xi[i] += A[i, j] * (y[j] - y[i])
                xa[i] += A[i, j] * (yt[j] - yt[i])
            if y0 is not None:
                xi[i] += g[i] * (y0[k] - y[i])
                xa[i] += g[i] * (y0[k] - yt[i])
        row_chi, row_phi, row_reset, u_new = [], [], [], np.zeros((N, m))
        for i in range(N):
            # steps 3-4: DoS, with the hold (dos-compensation) or a lost component read as 0 (mfac)
            Hd = np.diag(h[k, i])
            chi = Hd @ xa[i]
            if scheme == "dos-compensation":
                chi = chi + hold_decay * ((1.0 - h[k, i]) * chi_prev[i])
            # own measured output increment dy(k) = yt(k) - yt(k-1), yt(-1) = yt(0)
            dy_hist[i].append(yt[i] - (yt[i] if k == 0 else yt_prev[i]))
            # H(k-1) = [dy(k-1) .. dy(k-Ly), du(k-1) .. du(k-Lu)]
            parts = [dy(i, k - 1 - j) for j in range(Ly)] + [du(i, k - 1 - j) for j in range(Lu)]
            Hv = np.concatenate(parts) if parts else np.zeros(0)
            s = dy(i, k) if estimator == "output" else chi - chi_prev[i]
            P = phi[i] + rho * np.outer(s - phi[i] @ Hv, Hv) / (lam + Hv @ Hv)
            Pb = block(P, Ly + 1)
            flip = any(P0[p, q] != 0 and np.sign(Pb[p, q]) != np.sign(P0[p, q])
                       for p in range(n) for q in range(m))
            reset = bool(norm(P) < eps1 or np.linalg.norm(Hv) < eps2 or flip)
            if reset:
                P = phi0.copy()
            Pb = block(P, Ly + 1)
            den = mu + norm(Pb) ** 2
            if estimator == "neighborhood":
                un = u_prev[i] - eta[0] * Pb.T @ chi / den
            else:
                bracket = eta[Ly] * chi                        # eta_{Ly+1} xi(k), xi(k) = chi_i(k)
                for j in range(1, Ly + 1):
                    bracket = bracket - eta[j - 1] * block(P, j) @ dy(i, k - j + 1)
                for j in range(Ly + 2, Ly + Lu + 1):
                    bracket = bracket - eta[j - 1] * block(P, j) @ du(i, k + Ly - j + 1)
                un = u_prev[i] + Pb.T @ bracket / den
            d = un - u_prev[i]
            if limited:                  # the increment limit, for either law: clip, then u(k) = u(k-1) + du
                d = np.clip(d, -du_limit, du_limit)
                un = u_prev[i] + d
            du_hist[i].append(d)
            u_new[i] = un
            phi[i] = P
            chi_prev[i] = chi
            yt_prev[i] = yt[i].copy()
            row_chi.append(chi)
            row_phi.append(P.copy())
            row_reset.append(reset)
        y_next = np.zeros_like(y)
        for i in range(N):
            y_next[i] = np.asarray(plant_step(k, i, y[i].copy(), u_new[i].copy()), dtype=float).reshape(n)
        u_prev = u_new
        out["u"].append(u_new.copy())
        out["chi"].append(np.array(row_chi))
        out["phi_hat"].append(np.array(row_phi))
        out["reset"].append(np.array(row_reset, dtype=bool))
        out["delta"].append(delta)
        out["xi"].append(xi)
        out["xi_measured"].append(xa)
        y = y_next
    else:
        out["y"].append(y.copy())
        diverged_at = None if np.all(np.abs(y) <= 1e6) else T
    shapes = {"y": (n,), "u": (m,), "chi": (n,), "phi_hat": (n, width), "reset": (), "delta": (n,),
              "xi": (n,), "xi_measured": (n,)}
    arrays = {}
    for key, v in out.items():
        arrays[key] = np.array(v, dtype=bool if key == "reset" else float).reshape((len(v), N) + shapes[key])
    arrays["diverged_at"] = diverged_at
    return arrays
