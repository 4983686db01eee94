"""simulate() equals `axisid simulate` to the last digit (the CLI writes %.17g, which reads back
exactly), for every integrator, open and closed loop; arrays are float64 views; out= reuses."""
import numpy as np
import pytest

import axisid
from conftest import EMPS_MAP, SOURCE, cli

THETA4 = SOURCE / "datasets/models/theta4.json"
CHIRP = SOURCE / "datasets/theta4/validation_chirp.csv"
STEPS = SOURCE / "datasets/theta4/estimation_velocity.csv"
CHANNELS = ["u", "i", "w", "q", "q_m", "w_m"]


def cli_simulation(tmp_path, *args):
    out = tmp_path / "sim.csv"
    cli("simulate", *args, "--out", out, "--force")
    return axisid.read_log(out)


def assert_same(r, ref):
    assert np.array_equal(r.t, ref.t)
    for c in CHANNELS:
        assert np.array_equal(getattr(r, c), ref[c]), c


@pytest.mark.parametrize("integrator", ["exact", "cvode", "odeint"])
def test_closed_loop_equals_cli(tmp_path, integrator):
    ref = cli_simulation(tmp_path, "--model", THETA4, "--input", CHIRP, "--closed-loop",
                         "--integrator", integrator)
    r = axisid.simulate(axisid.load_model(THETA4), axisid.read_log(CHIRP), closed_loop=True,
                        integrator=integrator)
    assert_same(r, ref)


@pytest.mark.parametrize("integrator", ["exact", "cvode", "odeint"])
def test_open_loop_equals_cli(tmp_path, integrator):
    ref = cli_simulation(tmp_path, "--model", THETA4, "--input", STEPS, "--integrator",
                         integrator, "--initial-state", "log", "--hold", "foh")
    r = axisid.simulate(THETA4, STEPS, integrator=integrator, initial_state="log", hold="foh")
    assert_same(r, ref)


def test_emps_closed_loop_equals_cli(tmp_path, emps_mat):
    model = SOURCE / "datasets/emps/idim_ls_reference.json"
    ref = cli_simulation(tmp_path, "--model", model, "--input", emps_mat, "--map", EMPS_MAP,
                         "--closed-loop")
    r = axisid.simulate(model, emps_mat, map=EMPS_MAP, closed_loop=True)
    assert_same(r, ref)


def test_shapes_dtypes_views_and_out():
    m = axisid.load_model(THETA4)
    log = axisid.read_log(CHIRP)
    r = axisid.simulate(m, log, closed_loop=True)
    for c in ["t", *CHANNELS]:
        a = getattr(r, c)
        assert a.dtype == np.float64 and a.shape == (len(log),) and not a.flags.writeable
    w = r.w
    before = w.copy()
    m["k"] = 0.5
    again = axisid.simulate(m, log, closed_loop=True, out=r)
    assert again is r and not np.array_equal(w, before)  # the view shows the new run
    assert np.array_equal(w, axisid.simulate(m, log, closed_loop=True).w)
    with pytest.raises(ValueError, match="out holds 8001 samples"):
        axisid.simulate(m, log.segment(0, 100), closed_loop=True, out=r)


def test_arrays_in_and_integrators_agree():
    m = axisid.load_model(THETA4)
    log = axisid.read_log(CHIRP)
    a = axisid.simulate(m, t=log.t, reference=log["w_ref"], closed_loop=True)
    assert np.array_equal(a.q, axisid.simulate(m, log, closed_loop=True).q)
    c = axisid.simulate(m, t=log.t, reference=log["w_ref"], closed_loop=True, integrator="cvode")
    # The encoder quantisation in the loop turns integrator rounding into count flips: the
    # integrators agree to 1e-5 of the travel, not bit for bit.
    assert np.max(np.abs(a.q - c.q)) <= 1e-5 * np.max(np.abs(a.q))
    assert not np.array_equal(a.q, c.q)  # two integrators really ran


def test_simulate_errors():
    m = axisid.load_model(THETA4)
    log = axisid.read_log(CHIRP)
    with pytest.raises(ValueError, match="unknown integrator|cvode, odeint, exact"):
        axisid.simulate(m, log, integrator="euler")
    with pytest.raises(axisid.InputError, match="closed_loop=True needs a controller"):
        axisid.simulate(axisid.Model.paper(), log, closed_loop=True)
    no_u = axisid.Log(log.t, {"w": log["w"]}, source="no_u")
    with pytest.raises(axisid.InputError, match="no_u.*'u'"):
        axisid.simulate(m, no_u)
    with pytest.raises(ValueError, match="needs a log, or the arrays t and u"):
        axisid.simulate(m)
    with pytest.raises(ValueError, match="reference applies to closed loop"):
        axisid.simulate(m, t=log.t, u=log["u"], reference=log["w_ref"])
    with pytest.raises(ValueError, match="give a log or arrays"):
        axisid.simulate(m, log, u=log["u"])
