#!/usr/bin/env python3
"""The cost of calling axisid from Python (docs/benchmarks.md, "Python
against C++"): one closed-loop simulation of DATA_EMPS
(24 841 samples, the IDIM-LS model) through axisid.simulate against the same library call in
C++ (axisid-bench), in one run on this machine.

Two pairs:
  new result:  axisid.simulate(model, log, closed_loop=True)
               vs Simulate/EMPSClosedLoop/24841_1kHz/exact_new_result
  reused:      axisid.simulate(model, log, closed_loop=True, out=r)
               vs Simulate/EMPSClosedLoop/24841_1kHz/exact
The C++ side is measured before and after the Python side (the machine is shared and noisy) and
its two medians are averaged; each side's figure is the median over repetitions of the mean
time per call. Needs ../shared/datasets/emps (else it says so and exits 0), build/apps/axisid-bench
and build/python (make build). Usage: make bench-python [ARGS="--repetitions 15"]
"""
import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUILD = pathlib.Path(os.environ.get("AXISID_BUILD_DIR", ROOT / "build"))
sys.path.insert(0, str(BUILD / "python"))
import axisid  # noqa: E402

SHARED = pathlib.Path(os.environ.get("AXISID_SHARED_DIR", ROOT.parent / "shared"))
MAT = SHARED / "datasets/emps/DATA_EMPS.mat"
MODEL = ROOT / "datasets/emps/idim_ls_reference.json"
CPP = {"new": "Simulate/EMPSClosedLoop/24841_1kHz/exact_new_result",
       "reused": "Simulate/EMPSClosedLoop/24841_1kHz/exact"}


def cpp_medians(repetitions):
    filt = "^(" + "|".join(CPP.values()) + ")$"
    out = subprocess.run([str(BUILD / "apps/axisid-bench"), f"--benchmark_filter={filt}",
                          f"--benchmark_repetitions={repetitions}", "--benchmark_format=json",
                          "--benchmark_report_aggregates_only=true"],
                         check=True, capture_output=True, text=True).stdout
    runs = json.loads(out)["benchmarks"]
    med = {}
    for key, name in CPP.items():
        [b] = [b for b in runs if b["run_name"] == name and b.get("aggregate_name") == "median"]
        med[key] = b["real_time"] * {"ms": 1e-3, "us": 1e-6, "ns": 1e-9}[b["time_unit"]]
    return med


def py_median(call, repetitions, target=0.2):
    call()
    n = max(1, int(target / max(1e-6, timed(call, 1))))
    return statistics.median(timed(call, n) for _ in range(repetitions))


def timed(call, n):
    t0 = time.perf_counter()
    for _ in range(n):
        call()
    return (time.perf_counter() - t0) / n


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repetitions", type=int, default=15)
    ap.add_argument("--limit", type=float, default=1.10, help="largest accepted ratio")
    a = ap.parse_args()
    if not MAT.exists():
        print(f"python_vs_cpp: {MAT} not present, nothing measured")
        return 0
    model = axisid.load_model(MODEL)
    log = axisid.read_log(MAT, map="u=vir,q=qm,q_ref=qg")
    reused = axisid.simulate(model, log, closed_loop=True)
    before = cpp_medians(a.repetitions)
    py = {"new": py_median(lambda: axisid.simulate(model, log, closed_loop=True), a.repetitions),
          "reused": py_median(lambda: axisid.simulate(model, log, closed_loop=True, out=reused),
                              a.repetitions)}
    after = cpp_medians(a.repetitions)
    ok = True
    print(f"{'EMPS closed-loop simulation, 24841 samples':44} {'C++ [ms]':>16} {'Python [ms]':>12} {'ratio':>7}")
    for key, label in (("new", "new result"), ("reused", "result reused (out=)")):
        cpp = (before[key] + after[key]) / 2
        ratio = py[key] / cpp
        ok &= ratio <= a.limit
        print(f"{label:44} {cpp * 1e3:8.3f} ({before[key] * 1e3:.3f}/{after[key] * 1e3:.3f})"
              f" {py[key] * 1e3:12.3f} {ratio:7.3f}")
    print(f"Python costs at most {100 * (a.limit - 1):.0f} % more: {'yes' if ok else 'NO'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
