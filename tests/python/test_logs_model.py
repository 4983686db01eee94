"""Logs and model files through the Python module: values, shapes, dtypes, round trips and the
exceptions (InputError is a ValueError naming the file and the line, key or index)."""
import json

import numpy as np
import pytest

import axisid
from conftest import SOURCE

CHIRP = SOURCE / "datasets/theta4/validation_chirp.csv"
THETA4 = SOURCE / "datasets/models/theta4.json"


def test_read_log_arrays_shapes_and_dtypes():
    log = axisid.read_log(CHIRP)
    assert log.channels == ["w_ref", "u", "i", "w", "q"]
    assert len(log) == 8001 and log.Ts == 0.001
    for name in ["t", *log.channels]:
        a = log.t if name == "t" else log[name]
        assert a.dtype == np.float64 and a.shape == (8001,)
    assert log.units["w"] == "rad/s" and log.unit("u") == "mA"
    assert "w" in log and "d" not in log


def test_log_from_arrays_equals_the_file_bit_for_bit():
    log = axisid.read_log(CHIRP)
    built = axisid.Log(log.t, {c: log[c] for c in log.channels}, units=log.units,
                       sample_time=log.Ts, source="chirp")
    again = axisid.parse_log_csv(built.to_csv(), "again")
    for c in log.channels:
        assert np.array_equal(again[c], log[c])
    assert np.array_equal(again.t, log.t)


def test_log_from_arrays_refuses_bad_data_naming_column_and_index():
    t = np.arange(5) * 0.01
    with pytest.raises(axisid.InputError) as e:
        axisid.Log(t, {"u": [0, 1, np.nan, 3, 4]}, source="mine")
    assert str(e.value) == "mine: column 'u', index 2: value is NaN or infinite"
    assert isinstance(e.value, ValueError)
    assert (e.value.source, e.value.location) == ("mine", "column 'u', index 2")
    with pytest.raises(axisid.InputError, match=r"column 't', index 3: time not strictly"):
        axisid.Log([0, 1, 2, 2, 4], {"u": np.zeros(5)})
    with pytest.raises(ValueError, match="channel 'u': expected a 1-D array"):
        axisid.Log(t, {"u": np.zeros((5, 2))})


def test_read_log_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,u\n0,1\n0.001,x\n")
    with pytest.raises(axisid.InputError) as e:
        axisid.read_log(bad)
    assert str(e.value).startswith(f"{bad}: line 3, column 'u'")
    with pytest.raises(axisid.InputError, match="mapped column 'vir' not found"):
        axisid.read_log(CHIRP, map={"u": "vir"})
    with pytest.raises(axisid.InputError, match="missing channel|no channel|column 'd'"):
        axisid.read_log(CHIRP)["d"]


def test_model_round_trip_and_parameter_units(tmp_path):
    m = axisid.load_model(THETA4)
    assert m.parameters["w0"] == 730.97
    info = m.parameter_info
    assert info["T"]["unit"] == "s" and info["k"]["unit"] == "(rad/s)/mA"
    again = axisid.Model.from_dict(m.to_dict())
    assert again.to_json() == m.to_json()
    out = tmp_path / "m.json"
    m.save(out)
    assert axisid.load_model(out).to_json() == m.to_json()
    with pytest.raises(axisid.InputError, match="output exists"):
        m.save(out)
    m["T"] = 0.6
    assert m["T"] == 0.6 and m.copy()["T"] == 0.6
    with pytest.raises(KeyError, match="unknown parameter 'T2'"):
        m["T2"]


def test_bad_model_names_the_key():
    d = json.loads(THETA4.read_text())
    d["parameters"]["xi"] = -1
    with pytest.raises(axisid.InputError) as e:
        axisid.Model.from_dict(d, source="m.json")
    assert e.value.source == "m.json" and "xi" in str(e.value)
    d = json.loads(THETA4.read_text())
    d["structure"]["mechanics"] = "rubber"
    with pytest.raises(axisid.InputError, match="rubber"):
        axisid.Model.from_dict(d)


def test_a_fitted_model_gives_its_provenance_and_fit_record_and_saves_them_byte_for_byte(tmp_path):
    path = SOURCE / "tests/axis/data/fitted_by_c5bf688.json"
    m = axisid.load_model(path)
    on_disk = json.loads(path.read_text())
    assert m.provenance == on_disk["provenance"]
    assert m.fit_record == on_disk["fit"]
    assert m.provenance["options"]["seed"] == 7 and m.fit_record["free_parameters"][0] == "K"
    m.save(tmp_path / "again.json")
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()
    assert axisid.load_model(THETA4).provenance is None and axisid.load_model(THETA4).fit_record is None
    bad = dict(on_disk, provenance=dict(on_disk["provenance"], logs=[{"path": "a", "sha256": "00"}]))
    with pytest.raises(axisid.InputError, match=r"key 'provenance.logs\[0\].sha256'"):
        axisid.Model.from_dict(bad)
