"""The wrist through Python equals `axisid wrist ... --json` to the last digit (the CLI's
degrees are the library's radians divided by pi/180, as the test does)."""
import math

import numpy as np
import pytest

import axisid
from conftest import DEG, SOURCE, cli, cli_json

AXES = [SOURCE / f"datasets/fitted/theta{j}.json" for j in (4, 5, 6)]
SCENARIOS = SOURCE / "datasets/scenarios"


def deg(a):
    return [x / DEG for x in a]


def test_fk_equals_cli_and_vectorises():
    j = cli_json("wrist", "fk", "--joints", "10,20,30")
    p = axisid.fk([10 * DEG, 20 * DEG, 30 * DEG])
    assert p["axis"].tolist() == j["axis"] and p["tip"].tolist() == j["tip"]
    assert p["effector"].tolist() == j["effector"] and p["within_limits"] == j["within_limits"]
    q = np.array([[10 * DEG, 20 * DEG, 30 * DEG], [0, 0, 0], [0, 2.0, 0]])
    many = axisid.fk(q)
    assert many["tip"].shape == (3, 3) and many["tip"].dtype == np.float64
    assert many["tip"][0].tolist() == j["tip"]
    assert many["within_limits"].tolist() == [True, True, False]
    assert np.allclose(np.linalg.norm(many["axis"], axis=1), 1.0)
    with pytest.raises(ValueError, match="joints: expected 3 numbers or an \\(N, 3\\) array"):
        axisid.fk([1, 2])


@pytest.mark.parametrize("extra,kw", [([], {}),
                                      (["--theta4", "25"], {"theta4": 25 * DEG}),
                                      (["--strategy", "paper", "--current", "5,0,0"],
                                       {"strategy": "paper", "current": [5 * DEG, 0, 0]})])
def test_ik_equals_cli(extra, kw):
    axis = axisid.fk([0.3, 0.4, -0.2])["axis"]
    text = ",".join(repr(float(x)) for x in axis)
    j = cli_json("wrist", "ik", "--axis", text, *extra)
    r = axisid.ik([float(x) for x in text.split(",")], **kw)
    assert [deg(s) for s in r["solutions"]] == j["solutions"]
    assert [deg(s) for s in r["outside_limits"]] == j["outside_limits"]
    assert deg(r["chosen"]) == j["chosen"]
    assert r["status"] == j["status"] and r["theta4"] / DEG == j["theta4"]
    assert [(lo / DEG, hi / DEG, b) for lo, hi, b in r["feasible_theta4"]] == [
        (f["lower"], f["upper"], f["branch"]) for f in j["feasible_theta4"]]
    # FK of every solution points along the target.
    for s in r["solutions"] + r["outside_limits"]:
        assert np.allclose(axisid.fk(s)["axis"], axis, atol=1e-12)


def test_ik_refusals():
    with pytest.raises(ValueError, match="axis must be a unit vector"):
        axisid.ik([0, 0, 2])
    r = axisid.ik([0, 0, -1])
    assert r["chosen"] is None and r["status"].startswith("unreachable")


def test_errormap_equals_cli():
    j = cli_json("wrist", "errormap", "--pair", "t4t6", "--step", "15", "--range", "-90,90")
    m = axisid.errormap("t4t6", step=15 * DEG, lower=-90 * DEG, upper=90 * DEG)
    assert (m["min_mm"], m["max_mm"], m["max_gap_mm"]) == (j["min_mm"], j["max_mm"], j["max_gap_mm"])
    assert m["worst_mm"].shape == (13, 13) == m["upper_bound_mm"].shape
    assert m["first"].shape == (13,) and m["worst_mm"].max() == m["max_mm"]
    assert np.all(m["upper_bound_mm"] >= m["worst_mm"])
    i, k = np.unravel_index(np.argmax(m["worst_mm"]), m["worst_mm"].shape)
    # the CLI prints angles to 12 significant digits (no float noise from the radian round trip)
    assert [m["first"][i] / DEG, m["second"][k] / DEG] == pytest.approx(j["argmax_deg"], rel=1e-12, abs=1e-12)
    w = axisid.worst_case_tip_error([m["first"][i], 0.0, m["second"][k]])
    assert w["attained_mm"] == m["max_mm"] and w["worst_errors"].shape == (15,)


def test_workspace_equals_cli():
    j = cli_json("wrist", "workspace", "--step", "6")
    w = axisid.workspace(step=6 * DEG)
    assert w["reachable_fraction"] == j["reachable_fraction"]
    assert len(w["tilt"]) == j["directions"] and int(w["reachable"].sum()) == j["reachable_directions"]
    assert w["axis"].shape == (len(w["tilt"]), 3) and w["reachable"].dtype == np.bool_
    assert len(w["tilt"]) == w["tilt_count"] * w["azimuth_count"]


def test_calibrate_equals_cli_simulation():
    seed, configs = 3, 12
    j = cli_json("wrist", "calibrate", "--simulate", "--configs", configs, "--seed", seed)
    truth = axisid.random_errors(seed)
    q = axisid.informative_configurations(configs, seed + 1)
    ms = axisid.simulate_measurements(truth, q, seed=seed + 2)
    r = axisid.calibrate(q, ms["tip"], ms["axis"], normalize=False)  # the CLI's path
    names = axisid.error_names()
    lengths = set(names[:7])
    as_cli = {n: (v if n in lengths else v / DEG) for n, v in zip(names, r["estimate"])}
    assert as_cli == j["estimate"]
    assert r["not_identifiable"] == j["not_identifiable"] and r["rank"] == j["rank"]
    assert r["rms_tip_mm"] == j["rms_tip_mm"]
    check = axisid.random_configurations(2000, seed + 7777)
    assert axisid.max_tip_discrepancy(truth, r["estimate"], check) == j["worst_after_mm"]
    assert axisid.max_tip_discrepancy(truth, np.zeros(15), check) == j["worst_before_mm"]


def test_calibrate_from_measurement_file_equals_cli(tmp_path):
    f = tmp_path / "m.csv"
    cli("wrist", "calibrate", "--simulate", "--configs", "9", "--write-measurements", f)
    j = cli_json("wrist", "calibrate", "--measurements", f)
    a = np.loadtxt(f, delimiter=",", skiprows=1)
    r = axisid.calibrate(a[:, 0:3] * DEG, a[:, 3:6], a[:, 6:9])
    assert r["rms_tip_mm"] == j["rms_tip_mm"] and r["rms_axis_rad"] / DEG == j["rms_axis_deg"]
    with pytest.raises(axisid.InputError, match="axis: row 0: axis is not a unit vector"):
        axisid.calibrate(a[:, 0:3] * DEG, a[:, 3:6], 2 * a[:, 6:9])


@pytest.mark.parametrize("scenario", ["surgeon_repositioning", "encoder_fault"])
def test_wrist_simulation_equals_cli(tmp_path, scenario):
    path = SCENARIOS / f"{scenario}.json"
    out = tmp_path / "log.csv"
    j = cli_json("wrist", "simulate", "--scenario", path, "--axes", ",".join(map(str, AXES)),
                 "--out", out)
    run = axisid.simulate_wrist(path, AXES)
    m = run.metrics
    assert [m["rms_error"] / DEG, m["max_error"] / DEG, m["final_error"] / DEG] == [
        j["error_deg"]["rms"], j["error_deg"]["max"], j["error_deg"]["final"]]
    assert m["final_state"] == j["final_state"]
    assert [e["kind"] for e in m["events"]] == [e["kind"] for e in j["safety_events"]]
    assert m["peak_current"].tolist() == [j["peak_current"][f"theta{k}"] for k in (4, 5, 6)]
    assert run.to_csv() == out.read_text()
    log = run.log
    n = len(log["t"])
    assert log["q"].shape == (n, 3) and log["state"].dtype == np.uint8
    assert log["flags"].dtype == np.uint32 and log["error"].shape == (n,)


def test_wrist_simulation_errors(tmp_path):
    with pytest.raises(ValueError, match="three models"):
        axisid.simulate_wrist(SCENARIOS / "steady_hold.json", AXES[:2])
    bad = tmp_path / "bad.json"
    bad.write_text('{"duration": -1}')
    with pytest.raises(axisid.InputError, match="bad.json"):
        axisid.simulate_wrist(bad, AXES)
