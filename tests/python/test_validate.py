"""validate() equals `axisid validate --json` to the last digit; residuals and residual tests."""
import numpy as np
import pytest

import axisid
from conftest import EMPS_MAP, SHARED, SOURCE, cli_json

THETA4 = SOURCE / "datasets/fitted/theta4.json"
CHIRP = SOURCE / "datasets/theta4/validation_chirp.csv"


def nan_to_none(d):
    return {k: (None if v != v else v) for k, v in d.items()}


def assert_same_as_cli(v, j):
    assert nan_to_none(v.fit_percent) == j["fit_percent"]
    assert nan_to_none(v.relerr_percent) == j["relerr_percent"]
    assert nan_to_none(v.rmse) == j["rmse"]
    assert nan_to_none(v.max_abs_error) == j["max_abs_error"]
    for name, c in v.channels.items():
        for test, cj in ((c.whiteness, j["whiteness"][name]), (c.cross, j["cross_correlation"][name])):
            assert (test is not None) == cj["computed"]
            if test is not None:
                assert (test.passed, test.bound, test.lags_outside, test.peak_lag) == (
                    cj["passed"], cj["bound"], cj["lags_outside"], cj["peak_lag"])
                assert test.peak_value == cj["peak_value"]
    assert v.notes == j["notes"]
    assert list(v.initial_state) == [j["initial_state"]["q"], j["initial_state"]["w"]]


@pytest.mark.parametrize("closed", [False, True])
def test_validate_equals_cli(closed):
    args = ["validate", "--model", THETA4, "--log", CHIRP, "--skip", "20", "--max-lag", "30"]
    j = cli_json(*args, *(["--closed-loop"] if closed else []))
    v = axisid.validate(THETA4, CHIRP, closed_loop=closed, skip=20, max_lag=30)
    assert_same_as_cli(v, j)
    assert sorted(v.channels) == sorted(j["fit_percent"])  # the JSON object sorts its keys


def test_emps_cross_test_equals_cli(emps_mat):
    pulses = SHARED / "datasets/emps/DATA_EMPS_PULSES.mat"
    model = SOURCE / "datasets/emps/idim_ls_reference.json"
    mp = EMPS_MAP + ",d=pulses_N"
    j = cli_json("validate", "--model", model, "--log", pulses, "--map", mp, "--closed-loop",
                 "--skip", "50")
    v = axisid.validate(model, pulses, map=mp, closed_loop=True, skip=50)
    assert_same_as_cli(v, j)
    assert v.disturbance


def test_signals_residuals_and_tests():
    v = axisid.validate(THETA4, CHIRP, closed_loop=True, skip=20)
    n = len(axisid.read_log(CHIRP))
    assert v.t.shape == (n,) and v.input.shape == (n,) and v.input_name == "w_ref"
    w = v.channels["w"]
    assert w.measured.dtype == np.float64 and w.measured.shape == (n,)
    assert np.array_equal(w.residual, w.measured - w.simulated)
    assert np.array_equal(w.simulated, v.simulation.w_m)  # sensor outputs by default
    m = w.metrics
    assert m.samples == n - 20 and m.unit == "rad/s"
    assert m.fit_percent == axisid.fit_percent(w.measured[20:], w.simulated[20:])
    assert m.rmse == axisid.rmse(w.measured[20:], w.simulated[20:])
    q = v.channels["q"]
    if q.whiteness is not None:
        again = axisid.residual_autocorrelation(q.residual[20:])
        assert np.array_equal(again.values, q.whiteness.values)
        assert again.lags.dtype == np.int32 and again.lags.shape == (26,)
    x = axisid.input_residual_crosscorrelation(v.input[20:], q.residual[20:], max_lag=5)
    assert x.lags.tolist() == list(range(-5, 6)) and x.values.shape == (11,)


def test_validate_errors():
    with pytest.raises(ValueError, match="zero, model, log"):
        axisid.validate(THETA4, CHIRP, initial_state="somewhere")
    log = axisid.read_log(CHIRP)
    no_u = axisid.Log(log.t, {"w": log["w"]}, source="no_u.csv")
    with pytest.raises(axisid.InputError, match="no_u.csv"):
        axisid.validate(THETA4, no_u)
