"""fit() equals `axisid fit --json` to the last digit (EMPS and the paper axis), the progress
callback reaches Python (and its exception comes back), and the fit releases the GIL."""
import threading
import time

import numpy as np
import pytest

import axisid
from conftest import EMPS_MAP, SOURCE, cli_json

T4_TEMPLATE = SOURCE / "datasets/templates/theta4.json"
T4_LOGS = [SOURCE / "datasets/theta4/estimation_current.csv",
           SOURCE / "datasets/theta4/estimation_velocity.csv"]


def assert_same_as_cli(r, j):
    assert r.values == j["parameters"]
    assert r.std == j["std"]
    assert {n: p.std_statistical for n, p in r.parameters.items()} == j["std_statistical"]
    assert r.summary.final_cost == j["cost"]
    assert r.summary.evaluations == j["evaluations"]
    assert r.summary.converged == j["converged"]
    assert r.summary.warnings == j["warnings"]


def test_emps_fit_equals_cli(tmp_path, emps_mat):
    tmpl = SOURCE / "datasets/emps/fit_template.json"
    j = cli_json("fit", "--template", tmpl, "--log", emps_mat, "--map", EMPS_MAP, "--out",
                 tmp_path / "emps.json", "--quiet")
    r = axisid.fit(tmpl, emps_mat, map=EMPS_MAP)
    assert_same_as_cli(r, j)
    # The model written by the CLI holds the same values, std and intervals.
    cli_model = axisid.load_model(tmp_path / "emps.json").parameter_info
    for name, info in r.model.parameter_info.items():
        assert info["value"] == cli_model[name]["value"]
        assert info["std"] == cli_model[name]["std"]
        assert info["ci95"] == cli_model[name]["ci95"]


def test_paper_axis_fit_equals_cli_with_options(tmp_path):
    j = cli_json("fit", "--template", T4_TEMPLATE, *sum([["--log", l] for l in T4_LOGS], []),
                 "--out", tmp_path / "t4.json", "--quiet", "--fix", "tau_z=0", "--weight-q",
                 "0.5", "--threads", "1")
    messages = []
    r = axisid.fit(axisid.load_model(T4_TEMPLATE, partial=True),
                   [axisid.read_log(l) for l in T4_LOGS], fix={"tau_z": 0.0}, weight_q=0.5,
                   threads=1, progress=messages.append)
    assert_same_as_cli(r, j)
    assert r.parameters["tau_z"].fixed and r.parameters["tau_z"].std_error == 0
    assert any("stage" in m or "electronic" in m for m in messages), messages
    n = len(r.free_names)
    assert r.correlation.shape == (n, n) and r.correlation.dtype == np.float64
    assert np.allclose(np.diag(r.correlation), 1.0)
    assert [s.name for s in r.summary.stages] == ["electronic", "electromechanical", "joint"]
    for s in r.summary.stages:  # the report's column, consistent with the flag
        assert s.search in ("ran", "not needed", "not run"), s.search
        assert (s.search == "ran") == s.global_search, (s.name, s.search, s.decision)
    assert r.summary.stages[-1].search == "not needed"  # the joint stage starts from the stages'
    p = r.parameters["T"]
    assert p.unit == "s" and p.ci95[0] < p.value < p.ci95[1]
    assert "T" in r.summary.full_report()


def test_progress_exception_is_raised_after_the_fit():
    def boom(msg):
        raise RuntimeError("stop here: " + msg)
    with pytest.raises(RuntimeError, match="stop here"):
        axisid.fit(T4_TEMPLATE, T4_LOGS, progress=boom)


def test_fit_errors():
    with pytest.raises(ValueError, match="unknown local algorithm 'newton'"):
        axisid.fit(T4_TEMPLATE, T4_LOGS, local="newton")
    with pytest.raises(ValueError, match="fix: unknown parameter 'Tx'"):
        axisid.fit(T4_TEMPLATE, T4_LOGS, fix={"Tx": 1})
    log = axisid.read_log(T4_LOGS[1])
    bare = axisid.Log(log.t, {"q": log["q"]}, source="bare")
    with pytest.raises(axisid.InputError, match="bare"):
        axisid.fit(T4_TEMPLATE, bare)


def test_fit_releases_the_gil():
    """A fit in one thread while this one keeps running: without the GIL released, this loop
    would stall for the whole fit."""
    done = {}

    def work():
        t0 = time.perf_counter()
        done["result"] = axisid.fit(T4_TEMPLATE, T4_LOGS, threads=1)
        done["seconds"] = time.perf_counter() - t0

    th = threading.Thread(target=work)
    ticks = []
    th.start()
    while th.is_alive():
        ticks.append(time.perf_counter())
        sum(range(2000))  # pure Python work: needs the GIL
    th.join()
    # The fit takes 0.1-0.3 s now (docs/benchmarks.md, "The fit as least squares"); a pause of
    # this thread as long as the fit, what a held GIL gives, is still 20 switch intervals (5 ms)
    # or more.
    assert "result" in done and done["seconds"] > 0.05
    gaps = np.diff(ticks)
    # The longest pause of this thread is a small part of the fit (a switch interval is 5 ms).
    assert len(ticks) > 100 and gaps.max() < 0.25 * done["seconds"], (gaps.max(), done)
