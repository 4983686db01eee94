#!/usr/bin/python3
"""EMPS fits with plain scipy.optimize.least_squares: the peer of axisid's fit
(docs/benchmarks.md, "The fit as least squares").

What a competent Python user writes for the two EMPS fits, with numpy and scipy only (Debian
python3-numpy, python3-scipy): an exact piecewise simulator of the axis, the residual vector
of the same criterion as `axisid fit`, and `least_squares(method='trf')` with a finite-difference
Jacobian. Run with the system Python:

    /usr/bin/python3 apps/bench/peers/emps_scipy_fit.py closed [--data DIR] [--out model.json]
    /usr/bin/python3 apps/bench/peers/emps_scipy_fit.py open   [--data DIR] [--out model.json]

Each job prints one JSON line: parameters, cost (axisid's definition, sum of squared weighted
residuals), simulations (every call of the simulator: nfev plus the 4 per finite-difference
Jacobian), nfev, njev, seconds (wall, from the start of this process, imports and .mat reading
included), and for `open` the test RMSE in mm.

The model (axisid's `static` + `coulomb_viscous` + `inertia`, docs/model.md):

    M dw/dt = gtau u - Fv w - Fc sign(w) - offset,   dq/dt = w,   gtau = 35.15 N/V (fixed)

Karnopp stiction: at w = 0 the axis sticks while |gtau u - offset| <= Fc (axisid's guard
tolerance 1e-12 max(1, Fc, |offset|) included). The command is held (zero-order hold) over each
sample; within a sample the dynamics are linear, so the solution is analytic: w decays
exponentially (time constant M/Fv) toward the steady velocity (gtau u - offset -+ Fc)/Fv, and a
zero crossing of w is located in closed form, t* = tau ln(1 + w0/(-w_ss)); there the axis
sticks, or reverses when |gtau u - offset| > Fc. At most one crossing per sample (the held input
makes w monotone within it). Same conventions as axisid's exact path (libaxis simulator.cpp):
outputs are the states at the sample instants, u(k) is computed from q(k) with no delay.

closed: DATA_EMPS, the cascade controller in the loop exactly as axisid's `cascade_p_pd`
(libaxis/src/axis/controllers.cpp), clean clock Ts = 1 ms:
    qf(k) = (q(k) + q(k-1))/2,  w_m(k) = (qf(k) - qf(k-1))/Ts,
    u(k) = clamp(kp kv (qg(k) - q(k)) - kv w_m(k), -10, 10),  kp = 160.18, kv = 243.45,
controller reset with q(-1) = qf(-1) = q0; no encoder quantisation; initial state at rest at
q = 0 (axisid's default `--initial-state model` with a template that has no initial_state).
Residuals as axisid's input-error criterion (libident/src/fit.cpp, Problem::residuals): the
command u and the position q, each normalised by its spread in the log (population standard
deviation) and its length, weights 1 (u) and 0.2 (q):
    r = [ sqrt(1/N)/s_u (u_log - u_sim),  sqrt(0.2/N)/s_q (qm_log - q_sim) ],  cost = |r|^2.
Start: the naive point M 50, Fv 100, Fc 10, offset 0.

open: the nonlinear_benchmarks protocol. Train on DATA_EMPS, u = vir, y = qm, simulated open
loop from the logged vir with the log's own sample times (as axisid's open loop does; the
clock of the log jitters by up to 3.2e-8 s around k ms), initial state q0 = qm(0), w0 = 0
(axisid's `--initial-state log` on a log without w). Residual: the position alone,
sqrt(0.2/N)/s_q (qm - q_sim). Start: IDIM-LS computed here (not the published values): the
inverse model gtau vir = M a + Fv w + Fc sign(w) + offset by linear least squares, w and a from
qm filtered forward-backward (4th-order Butterworth, 20 Hz, scipy.signal.sosfiltfilt) and
central differences (numpy.gradient), samples with |w| < 2 % of max |w| left out (the same
recipe as axisid's own guess, docs/identification.md; scipy's filtfilt pads differently, so the
start is close to axisid's, not equal). Test: DATA_EMPS_PULSES open loop from vir; the initial
state (q0, w0 at sample 0) from the first 20 samples only, by a least-squares quadratic
qm(t) ~ q0 + w0 t + c t^2 over samples 0..19; score: RMSE of qm over samples 20..N-1, in mm.

Bounds (both jobs): M [1, 1000] kg, Fv [1, 2000] N s/m, Fc [0, 200] N, offset [-100, 100] N.
"""
import time

_T0 = time.perf_counter()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402
import scipy.io  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

# scipy.signal (about 0.2 s to import) is imported where the open-loop job needs it.

GTAU = 35.15          # N/V, fixed as in datasets/emps/fit_template.json
KP, KV = 160.18, 243.45
UMAX = 10.0
TS = 1e-3
WEIGHT_U, WEIGHT_Q = 1.0, 0.2   # axisid's default --weight-u, --weight-q
NAMES = ("M", "Fv", "Fc", "offset")
LOWER = np.array([1.0, 1.0, 0.0, -100.0])
UPPER = np.array([1000.0, 2000.0, 200.0, 100.0])
NAIVE_START = np.array([50.0, 100.0, 10.0, 0.0])
INIT_WINDOW = 20      # nonlinear_benchmarks: state_initialization_window_length


def default_data_dir():
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, "..", "..", "..", "..", "shared", "datasets", "emps"))


def load_mat(path):
    d = scipy.io.loadmat(path)
    out = {}
    for k in ("t", "qm", "qg", "vir", "pulses_N"):
        if k in d:
            out[k] = np.asarray(d[k], dtype=float).ravel()
    return out


def spread(y):
    """axisid's spread(): population standard deviation (RMS if the signal is constant)."""
    sd = float(np.sqrt(np.mean((y - y.mean()) ** 2)))
    rms = float(np.sqrt(np.mean(y ** 2)))
    s = sd if sd > 1e-12 * max(1.0, rms) else rms
    return s if s > 0 else 1.0


def _stick_tol(Fc, off):
    return 1e-12 * max(1.0, Fc, abs(off))


def _event_step(q, w, s, f, dt, Fc, Fv, tau, tol):
    """One sample from (q, w) in slip mode s (+1/-1) whose velocity reaches 0 within it.

    Returns (q, w, mode) at the end of the sample."""
    ws = (f - s * Fc) / Fv                       # steady velocity, of sign -s here
    x = w / (-ws) if ws != 0.0 else math.inf
    tc = tau * math.log1p(x) if x >= 0.0 else 0.0
    if tc >= dt:                                 # rounding: the crossing is at the sample end
        tc = dt
    q = q + ws * tc + tau * w                    # (w - ws)(1 - e^{-tc/tau}) = w at the crossing
    # At w = 0: reverse if the drive beats Coulomb friction the other way, else stick.
    if f > Fc and s < 0:
        m = 1
    elif f < -Fc and s > 0:
        m = -1
    else:
        m = 0
    r = dt - tc
    if m == 0 or r <= 0.0:
        return q, 0.0, m
    ws2 = (f - m * Fc) / Fv
    e = -math.expm1(-r / tau)
    return q + ws2 * (r - tau * e), ws2 * e, m


def simulate_closed_loop(theta, qg, d=None, q0=0.0, w0=0.0, K=GTAU, kp=KP, kv=KV, umax=UMAX,
                         Ts=TS):
    """Exact closed-loop simulation (cascade P/PD controller in the loop, clean clock Ts).

    Returns (u, q) at the sample instants (lists). The loop is sequential by nature (u(k)
    needs q(k)), so it is a plain Python loop with the per-sample constants precomputed."""
    M, Fv, Fc, off = (float(v) for v in theta)
    tau = M / Fv
    a = math.exp(-Ts / tau)
    b = -tau * math.expm1(-Ts / tau)             # integral of e^{-t/tau} over a sample
    tol = _stick_tol(Fc, off)
    fc_hi = Fc + tol
    kpkv = kp * kv
    qg = qg.tolist() if hasattr(qg, "tolist") else list(qg)
    n = len(qg)
    dl = (d.tolist() if hasattr(d, "tolist") else list(d)) if d is not None else None
    U = [0.0] * n
    Q = [0.0] * n
    q, w = float(q0), float(w0)
    mode = 1 if w > 0 else (-1 if w < 0 else 0)
    q_prev = qf_prev = q
    for k in range(n):
        qf = 0.5 * (q + q_prev)
        wm = (qf - qf_prev) / Ts
        qf_prev = qf
        q_prev = q
        u = kpkv * (qg[k] - q) - kv * wm
        if u > umax:
            u = umax
        elif u < -umax:
            u = -umax
        if dl is not None:
            u += dl[k]
        U[k] = u
        Q[k] = q
        f = K * u - off
        if mode == 0:
            if f > fc_hi:
                mode = 1
            elif f < -fc_hi:
                mode = -1
            else:
                continue                         # stuck for the whole sample
        if mode > 0:
            ws = (f - Fc) / Fv
            w1 = ws + (w - ws) * a
            if w1 >= 0.0:
                q += ws * Ts + (w - ws) * b
                w = w1
                continue
        else:
            ws = (f + Fc) / Fv
            w1 = ws + (w - ws) * a
            if w1 <= 0.0:
                q += ws * Ts + (w - ws) * b
                w = w1
                continue
        q, w, mode = _event_step(q, w, mode, f, Ts, Fc, Fv, tau, tol)
    return U, Q


def simulate_open_loop(theta, t, u, q0=0.0, w0=0.0, K=GTAU, chunk=2048):
    """Exact open-loop simulation from the held command u on the log's own sample times t.

    Vectorised: within a run of samples in one slip mode the plant is a linear first-order
    system, solved for a whole chunk at once on the non-uniform grid,
        w_j = E_j (w_0 + sum_{i<j} (1/E_{i+1} - 1/E_i) ws_i),   E_j = exp(-(t_j - t_0)/tau),
        q_{j+1} = q_j + ws_j dt_j + (w_j - ws_j) tau (1 - exp(-dt_j/tau)),
    (cumulative sums; chunks short enough that exp stays far from overflow); the first sample
    whose velocity changes sign is redone exactly in closed form (stick or reversal), and stick
    runs jump to the next sample where |K u - offset| exceeds Fc. Returns q at the samples."""
    M, Fv, Fc, off = (float(v) for v in theta)
    tau = M / Fv
    tol = _stick_tol(Fc, off)
    t = np.asarray(t, dtype=float)
    f = K * np.asarray(u, dtype=float) - off
    n = f.size
    dt = np.diff(t)
    B = -tau * np.expm1(-dt / tau)
    # next_slip[k]: first index >= k where a stuck axis breaks away (n if none).
    idx = np.where(np.abs(f) > Fc + tol, np.arange(n), n)
    next_slip = np.minimum.accumulate(idx[::-1])[::-1]
    span = max(1, min(chunk, int(30.0 * tau / max(float(dt.max()), 1e-300))))
    Q = np.empty(n)
    k = 0
    q, w = float(q0), float(w0)
    mode = 1 if w > 0 else (-1 if w < 0 else 0)
    while True:
        if k >= n - 1:
            Q[k] = q
            break
        if mode == 0:
            j = int(next_slip[k])
            if j >= n:
                Q[k:] = q
                break
            Q[k:j] = q
            k = j
            mode = 1 if f[k] > 0 else -1
            w = 0.0
            if k >= n - 1:
                Q[k] = q
                break
        m = min(n - 1 - k, span)                  # steps k .. k+m-1 -> states k+1 .. k+m
        ws = (f[k:k + m] - mode * Fc) / Fv
        tt = (t[k:k + m + 1] - t[k]) / tau
        inv = np.exp(tt)                          # 1/E_j
        incr = inv[:-1] * np.expm1(tt[1:] - tt[:-1]) * ws
        W = np.empty(m + 1)
        W[0] = w
        np.cumsum(incr, out=W[1:])
        W[1:] += w
        W *= np.exp(-tt)
        W[0] = w
        bad = np.flatnonzero(mode * W[1:] < 0.0)
        steps = int(bad[0]) if bad.size else m    # valid exact steps before the event
        dq = ws[:steps] * dt[k:k + steps] + (W[:steps] - ws[:steps]) * B[k:k + steps]
        Q[k] = q
        if steps:
            cq = np.cumsum(dq) + q
            Q[k + 1:k + steps + 1] = cq
            q = float(cq[-1])
            w = float(W[steps])
        k += steps
        if bad.size:                              # sample k has the zero crossing
            Q[k] = q
            q, w, mode = _event_step(q, w, mode, float(f[k]), float(dt[k]), Fc, Fv, tau, tol)
            k += 1
    return Q


def simulate_open_loop_scalar(theta, t, u, q0=0.0, w0=0.0, K=GTAU):
    """The same open-loop simulation as a plain per-sample loop (reference for the vectorised
    one; the two agree to round-off)."""
    M, Fv, Fc, off = (float(v) for v in theta)
    tau = M / Fv
    tol = _stick_tol(Fc, off)
    t = np.asarray(t, dtype=float)
    dts = np.diff(t).tolist()
    fs = (K * np.asarray(u, dtype=float) - off).tolist()
    n = len(fs)
    Q = [0.0] * n
    q, w = float(q0), float(w0)
    mode = 1 if w > 0 else (-1 if w < 0 else 0)
    for k in range(n):
        Q[k] = q
        if k == n - 1:
            break
        f, dt = fs[k], dts[k]
        if mode == 0:
            if f > Fc + tol:
                mode = 1
            elif f < -(Fc + tol):
                mode = -1
            else:
                continue
        ws = (f - mode * Fc) / Fv
        e = math.exp(-dt / tau)
        w1 = ws + (w - ws) * e
        if mode * w1 >= 0.0:
            q += ws * dt + (w - ws) * (-tau * math.expm1(-dt / tau))
            w = w1
        else:
            q, w, mode = _event_step(q, w, mode, f, dt, Fc, Fv, tau, tol)
    return np.array(Q)


def idim_ls(t, qm, vir, K=GTAU, cutoff_hz=20.0):
    """IDIM-LS: K vir = M a + Fv w + Fc sign(w) + offset by linear least squares."""
    from scipy.signal import butter, sosfiltfilt
    Ts = float(np.median(np.diff(t)))
    sos = butter(4, cutoff_hz, fs=1.0 / Ts, output="sos")
    qf = sosfiltfilt(sos, qm)
    w = np.gradient(qf, Ts)
    acc = np.gradient(w, Ts)
    keep = np.zeros(qm.size, dtype=bool)
    keep[2:-2] = True
    keep &= np.abs(w) >= 0.02 * np.abs(w).max()
    A = np.column_stack([acc, w, np.sign(w), np.ones_like(w)])[keep]
    th, *_ = np.linalg.lstsq(A, K * vir[keep], rcond=None)
    return th  # M, Fv, Fc, offset


def initial_state_from_window(t, qm, n=INIT_WINDOW):
    """(q0, w0) at sample 0 from samples 0..n-1 only: least-squares quadratic in t."""
    tt = t[:n] - t[0]
    c = np.polyfit(tt, qm[:n], 2)
    return float(c[2]), float(c[1])


class Counter:
    def __init__(self, fun):
        self.fun = fun
        self.calls = 0

    def __call__(self, x):
        self.calls += 1
        return self.fun(x)


def solve(residual, x0):
    x0 = np.clip(x0, LOWER + 1e-9 * (UPPER - LOWER), UPPER - 1e-9 * (UPPER - LOWER))
    fun = Counter(residual)
    r = least_squares(fun, x0, jac="2-point", bounds=(LOWER, UPPER), method="trf",
                      x_scale="jac")
    return r, fun.calls


def closed_problem(data_dir):
    """The closed-loop residual vector (axisid's input-error criterion) on DATA_EMPS."""
    d = load_mat(os.path.join(data_dir, "DATA_EMPS.mat"))
    u_log, q_log, qg = d["vir"], d["qm"], d["qg"]
    n = q_log.size
    fu = math.sqrt(WEIGHT_U / n) / spread(u_log)
    fq = math.sqrt(WEIGHT_Q / n) / spread(q_log)

    def residual(th):
        U, Q = simulate_closed_loop(th, qg)
        return np.concatenate([fu * (u_log - np.asarray(U)), fq * (q_log - np.asarray(Q))])

    return residual


def open_problem(data_dir):
    """The open-loop residual vector on DATA_EMPS (position only) and the IDIM-LS start."""
    d = load_mat(os.path.join(data_dir, "DATA_EMPS.mat"))
    t, q_log, vir = d["t"], d["qm"], d["vir"]
    n = q_log.size
    fq = math.sqrt(WEIGHT_Q / n) / spread(q_log)
    q0 = float(q_log[0])

    def residual(th):
        return fq * (q_log - simulate_open_loop(th, t, vir, q0, 0.0))

    return residual, idim_ls(t, q_log, vir)


def job_closed(data_dir):
    r, sims = solve(closed_problem(data_dir), NAIVE_START)
    return {"job": "closed", "start": dict(zip(NAMES, NAIVE_START.tolist())),
            "start_kind": "naive", "x": r.x}, r, sims


def job_open(data_dir):
    residual, start = open_problem(data_dir)
    r, sims = solve(residual, start)
    te = load_mat(os.path.join(data_dir, "DATA_EMPS_PULSES.mat"))
    tq0, tw0 = initial_state_from_window(te["t"], te["qm"])
    qs = simulate_open_loop(r.x, te["t"], te["vir"], tq0, tw0)
    e = te["qm"][INIT_WINDOW:] - qs[INIT_WINDOW:]
    rmse_mm = 1e3 * float(np.sqrt(np.mean(e ** 2)))
    # The same from q0 = qm(0), w0 = 0 (the training convention), to show how much the score
    # of an open-loop simulation of this axis moves with the initial state.
    qs0 = simulate_open_loop(r.x, te["t"], te["vir"], float(te["qm"][0]), 0.0)
    e0 = te["qm"][INIT_WINDOW:] - qs0[INIT_WINDOW:]
    return {"job": "open", "start": dict(zip(NAMES, start.tolist())), "start_kind": "IDIM-LS",
            "x": r.x, "test_rmse_mm": rmse_mm,
            "test_initial_state": {"q": tq0, "w": tw0},
            "test_rmse_mm_log_state": 1e3 * float(np.sqrt(np.mean(e0 ** 2)))}, r, sims


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("job", choices=("closed", "open"))
    ap.add_argument("--data", default=default_data_dir(),
                    help="folder with DATA_EMPS.mat and DATA_EMPS_PULSES.mat "
                         "(default ../shared/datasets/emps of the repository)")
    ap.add_argument("--out", help="also write the fitted model as an axisid model file")
    a = ap.parse_args(argv)
    if not os.path.isfile(os.path.join(a.data, "DATA_EMPS.mat")):
        print(json.dumps({"skipped": True, "reason": f"no DATA_EMPS.mat in {a.data}"}))
        return 0
    info, r, sims = job_closed(a.data) if a.job == "closed" else job_open(a.data)
    x = info.pop("x")
    out = {"job": info.pop("job"), "parameters": dict(zip(NAMES, x.tolist())),
           "cost": float(2.0 * r.cost), "simulations": sims, "nfev": int(r.nfev),
           "njev": int(r.njev) if r.njev is not None else None, "status": int(r.status),
           "message": r.message, **info, "seconds": time.perf_counter() - _T0}
    if a.out:
        model = {"structure": {"electronic": "static", "nonlinearity": "coulomb_viscous",
                               "mechanics": "inertia"},
                 "parameters": {"K": GTAU, **out["parameters"]},
                 "controller": {"type": "cascade_p_pd", "Ts": TS, "kp": KP, "kv": KV,
                                "u_max": UMAX, "velocity_estimate": "averaged"},
                 "units": {"u": "V", "i": "N", "w": "m/s", "q": "m"}}
        with open(a.out, "w") as fh:
            json.dump(model, fh, indent=1)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
