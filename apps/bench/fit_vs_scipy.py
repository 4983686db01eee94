#!/usr/bin/python3
"""axisid's EMPS fits against a plain scipy least_squares peer, in one run
(docs/benchmarks.md, "The fit as least squares").

    /usr/bin/python3 apps/bench/fit_vs_scipy.py [--repeat 3] [--json]     (or: make bench-fit)

Times whole processes, log file to parameters, of

  axisid closed   axisid fit --template datasets/emps/fit_template.json --log DATA_EMPS.mat
                      --map u=vir,q=qm,q_ref=qg --out <tmp> --json --quiet
  scipy closed    apps/bench/peers/emps_scipy_fit.py closed
  axisid open     axisid fit ... --map u=vir,q=qm --initial-state log --out <tmp> --json --quiet
  scipy open      apps/bench/peers/emps_scipy_fit.py open

interleaved in that order, --repeat times (default 3), and reports the medians (wall time of
the whole process, measured here), the simulations each used (axisid: the "evaluations" its
--json reports; scipy: every simulator call, nfev + 4 per finite-difference Jacobian), the
ratios peer/axisid, a check that both minimise one criterion (the peer's residual vector at
axisid's fitted parameters against axisid's reported cost), and the cross-test errors of the
fitted models, every model scored by one yardstick (axisid's own commands, the same for both):

  closed loop: `axisid validate --model <fitted> --log DATA_EMPS_PULSES.mat
               --map u=vir,q=qm,q_ref=qg,d=pulses_N --closed-loop --skip 50 --json`,
               relative errors (%) of position, velocity (derived from q, 100 Hz) and force (= u);
  open loop:   the nonlinear_benchmarks protocol: `axisid simulate` open loop from vir on
               DATA_EMPS_PULSES, RMSE of qm over samples 20..N-1 in mm, from two initial states:
               "window" (q0, w0 at sample 0 from a least-squares quadratic over samples 0..19,
               the state the protocol's 20-sample window allows; the headline figure) and
               "log" (q0 = qm(0), w0 = 0: axisid's --initial-state log, as in training).

It also checks that the peer's Python simulator and axisid's exact path agree (closed and open
loop, both logs, the published IDIM-LS parameters and the peer's closed-loop fit): the maximum
differences of q and u against `axisid simulate` (--no-check skips it).

Options: --repeat N, --json (one JSON object on stdout), --save FILE (the JSON too),
--jobs closed|open|closed,open, --axisid PATH (default build/apps/axisid), --data DIR,
--python PATH (the peer's interpreter).

Without ../shared/datasets/emps it says so and exits 0 (nothing to measure). The peer runs on
the system Python (/usr/bin/python3) with Debian's python3-numpy and python3-scipy.
"""
import argparse
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
PEER = os.path.join(HERE, "peers", "emps_scipy_fit.py")
TEMPLATE = os.path.join(ROOT, "datasets", "emps", "fit_template.json")
IDIM_LS = os.path.join(ROOT, "datasets", "emps", "idim_ls_reference.json")
NAMES = ("M", "Fv", "Fc", "offset")


def run(cmd, what):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    secs = time.perf_counter() - t0
    if p.returncode != 0:
        sys.stderr.write(f"fit_vs_scipy: {what} failed (exit {p.returncode}):\n  {' '.join(cmd)}\n"
                         f"{p.stderr[-4000:]}\n")
        raise SystemExit(1)
    return p.stdout, secs


def last_json_line(text):
    """The JSON object a command printed: all of stdout (axisid pretty-prints it), else the
    last line that is one."""
    try:
        return json.loads(text)
    except ValueError:
        pass
    for line in reversed(text.strip().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            return json.loads(line)
    raise ValueError("no JSON in output:\n" + text[-2000:])


def model_file(params, path, initial_state=None):
    with open(TEMPLATE) as fh:
        m = json.load(fh)
    m.pop("fixed", None)
    m.pop("bounds", None)
    m["parameters"] = {"K": m["parameters"]["K"], **{k: float(params[k]) for k in NAMES}}
    if initial_state is not None:
        m["initial_state"] = {"q": float(initial_state[0]), "w": float(initial_state[1])}
    with open(path, "w") as fh:
        json.dump(m, fh, indent=1)
    return path


def read_sim_csv(path):
    import numpy as np
    with open(path) as fh:
        lines = [ln for ln in fh if not ln.startswith("#") and ln.strip()]
    head = lines[0].strip().split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return {h: data[:, i] for i, h in enumerate(head)}


def load_peer():
    sys.dont_write_bytecode = True   # no __pycache__ in the source tree
    spec = importlib.util.spec_from_file_location("emps_scipy_fit", PEER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class Bench:
    def __init__(self, a, tmp):
        self.a, self.tmp = a, tmp
        self.emps = os.path.join(a.data, "DATA_EMPS.mat")
        self.pulses = os.path.join(a.data, "DATA_EMPS_PULSES.mat")
        self.n = 0

    def tmpfile(self, stem, ext):
        self.n += 1
        return os.path.join(self.tmp, f"{stem}_{self.n}.{ext}")

    # --- the four timed jobs -----------------------------------------------------------------
    def axisid_fit(self, kind):
        out = self.tmpfile(f"axisid_{kind}", "json")
        cmd = [self.a.axisid, "fit", "--template", TEMPLATE, "--log", self.emps, "--out", out,
               "--json", "--quiet"]
        cmd += (["--map", "u=vir,q=qm,q_ref=qg"] if kind == "closed"
                else ["--map", "u=vir,q=qm", "--initial-state", "log"])
        stdout, secs = run(cmd, f"axisid fit ({kind} loop)")
        j = last_json_line(stdout)
        return {"seconds": secs, "self_seconds": j.get("seconds"),
                "evaluations": j.get("evaluations"),
                "simulations": j.get("evaluations"),
                "cost": j.get("cost"), "parameters": {k: j["parameters"][k] for k in NAMES},
                "converged": j.get("converged"), "warnings": j.get("warnings", []),
                "model": out}

    def peer_fit(self, kind):
        cmd = [self.a.python, PEER, kind, "--data", self.a.data]
        stdout, secs = run(cmd, f"scipy peer ({kind} loop)")
        j = last_json_line(stdout)
        j["self_seconds"] = j.pop("seconds")
        j["seconds"] = secs
        return j

    # --- yardsticks ----------------------------------------------------------------------------
    def closed_crosstest(self, model):
        stdout, _ = run([self.a.axisid, "validate", "--model", model, "--log", self.pulses,
                         "--map", "u=vir,q=qm,q_ref=qg,d=pulses_N", "--closed-loop", "--skip",
                         "50", "--json"], "axisid validate (PULSES, closed loop)")
        r = last_json_line(stdout)["relerr_percent"]
        return {"position": r.get("q"), "velocity": r.get("w"), "force": r.get("u")}

    def axisid_simulate(self, model, log, closed, mapping, initial):
        out = self.tmpfile("sim", "csv")
        cmd = [self.a.axisid, "simulate", "--model", model, "--input", log, "--map", mapping,
               "--out", out, "--initial-state", initial, "--force"]
        if closed:
            cmd.append("--closed-loop")
        run(cmd, "axisid simulate")
        return read_sim_csv(out)

    def open_test_rmse(self, params, peer):
        import numpy as np
        te = peer.load_mat(self.pulses)
        w0state = peer.initial_state_from_window(te["t"], te["qm"])
        res = {}
        for label, state, policy in (("window", w0state, "model"), ("log", None, "log")):
            mf = model_file(params, self.tmpfile("open_model", "json"), state)
            s = self.axisid_simulate(mf, self.pulses, False, "u=vir,q=qm", policy)
            e = te["qm"][peer.INIT_WINDOW:] - s["q"][peer.INIT_WINDOW:]
            res[label] = 1e3 * float(np.sqrt(np.mean(e ** 2)))
        res["window_state"] = {"q": w0state[0], "w": w0state[1]}
        return res

    def simulator_agreement(self, peer, params, label):
        """Max |q_peer - q_axisid| (m) and |u_peer - u_axisid| (V), the same parameters."""
        import numpy as np
        out = []
        th = [params[k] for k in NAMES]
        de, dp = peer.load_mat(self.emps), peer.load_mat(self.pulses)
        mf = model_file(params, self.tmpfile("agree_model", "json"))
        # Closed loop from rest (axisid's default initial state), DATA_EMPS and PULSES + d.
        for name, log, d, mapping in (
                ("closed loop, DATA_EMPS", self.emps, None, "u=vir,q=qm,q_ref=qg"),
                ("closed loop, PULSES + d", self.pulses, dp["pulses_N"],
                 "u=vir,q=qm,q_ref=qg,d=pulses_N")):
            src = de if log == self.emps else dp
            U, Q = peer.simulate_closed_loop(th, src["qg"], d)
            s = self.axisid_simulate(mf, log, True, mapping, "model")
            out.append({"case": name, "parameters": label,
                        "max_abs_dq_m": float(np.abs(np.asarray(Q) - s["q"]).max()),
                        "max_abs_du_V": float(np.abs(np.asarray(U) - s["u"]).max()),
                        "max_abs_q_m": float(np.abs(s["q"]).max())})
        # Open loop from vir: DATA_EMPS from (qm(0), 0), PULSES from the window state.
        ws = peer.initial_state_from_window(dp["t"], dp["qm"])
        for name, log, src, state, policy in (
                ("open loop, DATA_EMPS", self.emps, de, (de["qm"][0], 0.0), "log"),
                ("open loop, PULSES (window state)", self.pulses, dp, ws, "model")):
            mf2 = model_file(params, self.tmpfile("agree_model", "json"), state)
            qv = peer.simulate_open_loop(th, src["t"], src["vir"], *state)
            qs = peer.simulate_open_loop_scalar(th, src["t"], src["vir"], *state)
            s = self.axisid_simulate(mf2, log, False, "u=vir,q=qm", policy)
            out.append({"case": name, "parameters": label,
                        "max_abs_dq_m": float(np.abs(qv - s["q"]).max()),
                        "max_abs_dq_vectorised_vs_loop_m": float(np.abs(qv - qs).max()),
                        "max_abs_q_m": float(np.abs(s["q"]).max())})
        return out


def med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


def machine():
    info = {"python": sys.version.split()[0], "platform": platform.platform(),
            "cpus": os.cpu_count()}
    try:
        info["load_average"] = os.getloadavg()
    except OSError:
        pass
    try:
        with open("/proc/cpuinfo") as fh:
            for ln in fh:
                if ln.startswith("model name"):
                    info["cpu"] = ln.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        rev = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--", "libaxis",
                                "libident", "apps"], capture_output=True, text=True).stdout.strip()
        info["commit"] = rev + (" (work tree modified)" if dirty else "")
    except OSError:
        pass
    return info


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each job (default 3); medians")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    ap.add_argument("--axisid", default=os.path.join(ROOT, "build", "apps", "axisid"))
    ap.add_argument("--data", default=os.path.normpath(os.path.join(ROOT, "..", "shared",
                                                                    "datasets", "emps")))
    ap.add_argument("--python", default="/usr/bin/python3",
                    help="interpreter of the peer (default /usr/bin/python3, Debian's scipy)")
    ap.add_argument("--jobs", default="closed,open",
                    help="closed, open or both (default closed,open)")
    ap.add_argument("--save", metavar="FILE", help="also write the JSON result to FILE")
    ap.add_argument("--no-check", action="store_true",
                    help="skip the simulator agreement check")
    a = ap.parse_args(argv)
    jobs = [j for j in a.jobs.split(",") if j]
    if a.repeat < 1 or any(j not in ("closed", "open") for j in jobs):
        ap.error("--repeat must be >= 1 and --jobs a subset of closed,open")

    need = [os.path.join(a.data, f) for f in ("DATA_EMPS.mat", "DATA_EMPS_PULSES.mat")]
    if not all(os.path.isfile(p) for p in need):
        msg = (f"fit_vs_scipy: SKIPPED: the EMPS data are not there ({a.data} needs "
               "DATA_EMPS.mat and DATA_EMPS_PULSES.mat); nothing measured")
        print(json.dumps({"skipped": True, "reason": msg}) if a.json else msg)
        return 0
    if not os.access(a.axisid, os.X_OK):
        sys.stderr.write(f"fit_vs_scipy: {a.axisid} not found: build it first (make build)\n")
        return 1
    chk = subprocess.run([a.python, "-c", "import numpy, scipy; print(scipy.__version__)"],
                         capture_output=True, text=True)
    if chk.returncode != 0:
        sys.stderr.write(f"fit_vs_scipy: {a.python} cannot import numpy and scipy; on Debian: "
                         "apt-get install python3-numpy python3-scipy\n")
        return 1
    try:
        peer = load_peer()
    except ImportError as e:
        sys.stderr.write(f"fit_vs_scipy: cannot load the peer ({e}); run this script with "
                         "/usr/bin/python3 (Debian's numpy and scipy)\n")
        return 1

    info = machine()
    info["scipy"] = chk.stdout.strip()
    info["axisid"] = {"path": a.axisid,
                      "modified": time.strftime("%Y-%m-%d %H:%M:%S",
                                                time.localtime(os.path.getmtime(a.axisid)))}
    with tempfile.TemporaryDirectory(prefix="axisid-fit-vs-scipy-") as tmp:
        b = Bench(a, tmp)
        runs = {(p, j): [] for j in jobs for p in ("axisid", "scipy")}
        for rep in range(a.repeat):
            for j in jobs:
                if not a.json:
                    print(f"run {rep + 1}/{a.repeat}: axisid {j} loop ...", file=sys.stderr,
                          flush=True)
                runs[("axisid", j)].append(b.axisid_fit(j))
                if not a.json:
                    print(f"run {rep + 1}/{a.repeat}: scipy {j} loop ...", file=sys.stderr,
                          flush=True)
                runs[("scipy", j)].append(b.peer_fit(j))
        info["load_average_end"] = os.getloadavg()

        result = {"machine": info, "repeat": a.repeat, "jobs": {}}
        for j in jobs:
            entry = {}
            for p in ("axisid", "scipy"):
                rs = runs[(p, j)]
                first = rs[0]
                same = all(r["parameters"] == first["parameters"] for r in rs)
                entry[p] = {"seconds_median": med([r["seconds"] for r in rs]),
                            "seconds_all": [r["seconds"] for r in rs],
                            "self_seconds_median": med([r.get("self_seconds") for r in rs]),
                            "simulations": first["simulations"],
                            "cost": first["cost"], "parameters": first["parameters"],
                            "parameters_identical_across_runs": same}
                if p == "axisid":
                    entry[p]["evaluations_reported"] = first["evaluations"]
                    entry[p]["warnings"] = first["warnings"]
                else:
                    entry[p].update({k: first[k] for k in ("nfev", "njev", "message", "start",
                                                          "start_kind")})
                    if "test_rmse_mm" in first:
                        entry[p]["self_reported_test_rmse_mm"] = first["test_rmse_mm"]
            # One criterion: axisid's reported cost against the peer's residual vector at
            # axisid's fitted parameters (equal to round-off when both minimise the same thing).
            prob = peer.closed_problem(a.data) if j == "closed" else peer.open_problem(a.data)[0]
            rv = prob([entry["axisid"]["parameters"][k] for k in NAMES])
            entry["criterion_check"] = {"axisid_cost": entry["axisid"]["cost"],
                                        "peer_cost_at_axisid_parameters": float(rv @ rv)}
            pa = entry["axisid"]["seconds_median"]
            entry["ratio_time_scipy_over_axisid"] = entry["scipy"]["seconds_median"] / pa
            entry["ratio_simulations_scipy_over_axisid"] = (
                entry["scipy"]["simulations"] / entry["axisid"]["simulations"])
            # Cross-tests of the models of the first run (the fits are deterministic).
            peer_model = model_file(entry["scipy"]["parameters"],
                                    os.path.join(tmp, f"scipy_{j}.json"))
            if j == "closed":
                entry["axisid"]["pulses_relerr_percent"] = b.closed_crosstest(
                    runs[("axisid", j)][0]["model"])
                entry["scipy"]["pulses_relerr_percent"] = b.closed_crosstest(peer_model)
            else:
                entry["axisid"]["pulses_rmse_mm"] = b.open_test_rmse(
                    entry["axisid"]["parameters"], peer)
                entry["scipy"]["pulses_rmse_mm"] = b.open_test_rmse(
                    entry["scipy"]["parameters"], peer)
            result["jobs"][j] = entry

        if not a.no_check:
            with open(IDIM_LS) as fh:
                ref = json.load(fh)["parameters"]
            agree = b.simulator_agreement(peer, {k: ref[k] for k in NAMES}, "IDIM-LS")
            if "closed" in result["jobs"]:
                agree += b.simulator_agreement(peer, result["jobs"]["closed"]["scipy"]["parameters"],
                                               "scipy closed-loop fit")
            result["simulator_agreement"] = agree

    if a.save:
        with open(a.save, "w") as fh:
            json.dump(result, fh, indent=1)
    if a.json:
        print(json.dumps(result))
        return 0
    print_tables(result)
    return 0


def print_tables(r):
    m = r["machine"]
    print(f"EMPS fits, axisid against a plain scipy least_squares script, whole processes (log "
          f"file to parameters), median of {r['repeat']} runs")
    print(f"machine: {m.get('cpu', '?')}, {m.get('cpus')} CPUs, python {m['python']}, scipy "
          f"{m.get('scipy')}, commit {m.get('commit', '?')}, load "
          f"{' '.join(f'{x:.2f}' for x in m.get('load_average', ()))} -> "
          f"{' '.join(f'{x:.2f}' for x in m.get('load_average_end', ()))}")
    print(f"axisid: {m['axisid']['path']} (built {m['axisid']['modified']})")
    print()
    print(f"{'job':<12} {'program':<7} {'seconds':>8} {'(all runs)':<36} {'simulations':>11} "
          f"{'cost':>12}  {'peer/axisid time':>16} {'peer/axisid sims':>16}")
    for j, e in r["jobs"].items():
        for p in ("axisid", "scipy"):
            x = e[p]
            sims = f"{x['simulations']}" + ("*" if p == "axisid" else "")
            allr = ", ".join(f"{s:.3f}" for s in x["seconds_all"])
            ratio = (f"{e['ratio_time_scipy_over_axisid']:.3f}" if p == "scipy" else "")
            sratio = (f"{e['ratio_simulations_scipy_over_axisid']:.3f}" if p == "scipy" else "")
            print(f"{j + ' loop' if p == 'axisid' else '':<12} {p:<7} "
                  f"{x['seconds_median']:>8.3f} {allr:<36} {sims:>11} {x['cost']:>12.6g}  "
                  f"{ratio:>16} {sratio:>16}")
    print("  * axisid: the \"evaluations\" it reports (the BOBYQA/NLopt fit of commit a676523 "
          "counts cost evaluations only, not the 1 + 2 x 4 simulations of its uncertainty "
          "Jacobian); scipy: every call of the simulator (nfev + 4 per Jacobian). The peer "
          "computes no uncertainty.")
    print()
    for j, e in r["jobs"].items():
        print(f"{j} loop, fitted parameters:")
        for p in ("axisid", "scipy"):
            pr = e[p]["parameters"]
            print(f"  {p:<7} " + "  ".join(f"{k} {pr[k]:.6g}" for k in NAMES)
                  + ("" if e[p]["parameters_identical_across_runs"] else "  (varied across runs)"))
        cc = e["criterion_check"]
        print(f"  criterion check: axisid's cost {cc['axisid_cost']:.10g}, the peer's residual at "
              f"axisid's parameters {cc['peer_cost_at_axisid_parameters']:.10g}")
        if j == "closed":
            print("  cross-test DATA_EMPS_PULSES, closed loop, skip 50 (axisid validate), "
                  "relative error %:")
            print(f"    {'':<7} {'position':>10} {'velocity':>10} {'force':>10}")
            for p in ("axisid", "scipy"):
                x = e[p]["pulses_relerr_percent"]
                print(f"    {p:<7} {fmt(x['position'], '10.6f')} {fmt(x['velocity'], '10.4f')} "
                      f"{fmt(x['force'], '10.4f')}")
        else:
            ws = e["axisid"]["pulses_rmse_mm"]["window_state"]
            print("  test DATA_EMPS_PULSES, open loop from vir (axisid simulate), RMSE of qm over "
                  "samples 20..N-1, mm:")
            print(f"    {'':<7} {'window state':>13} {'log state':>10}")
            for p in ("axisid", "scipy"):
                x = e[p]["pulses_rmse_mm"]
                print(f"    {p:<7} {x['window']:>13.4f} {x['log']:>10.4f}")
            print(f"    window state: q0 = {ws['q']:.6g} m, w0 = {ws['w']:.6g} m/s at sample 0 "
                  "(least-squares quadratic over samples 0..19); log state: q0 = qm(0), w0 = 0")
            if "self_reported_test_rmse_mm" in e["scipy"]:
                print(f"    (the peer's own simulator, window state: "
                      f"{e['scipy']['self_reported_test_rmse_mm']:.4f} mm)")
        print()
    if "simulator_agreement" in r:
        print("simulator agreement, peer (Python) against axisid simulate (exact path):")
        for c in r["simulator_agreement"]:
            extra = ""
            if "max_abs_du_V" in c:
                extra = f", max |du| {c['max_abs_du_V']:.3g} V"
            if "max_abs_dq_vectorised_vs_loop_m" in c:
                extra = (f", vectorised vs loop {c['max_abs_dq_vectorised_vs_loop_m']:.3g} m")
            print(f"  {c['case']:<34} {c['parameters']:<22} max |dq| {c['max_abs_dq_m']:.3g} m "
                  f"(max |q| {c['max_abs_q_m']:.3g} m){extra}")


if __name__ == "__main__":
    sys.exit(main())
