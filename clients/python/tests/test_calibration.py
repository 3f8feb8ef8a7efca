"""Calibration.load / apply against `tensorcal apply` (to 1e-9 relative)."""

import json

import numpy as np
import pandas as pd
import pytest

import tensorcal

B_COLS = [f"b{n}_{a}_nT" for n in range(1, 5) for a in "xyz"]
TENSOR_COLS = ["Bxx", "Bxy", "Bxz", "Byx", "Byy", "Byz"]


def assert_close(py, cpp, what, group=1):
    """1e-9 relative, for vectors and tensors relative to their norm: each value
    against the norm of the `group` values it belongs to (a sensor's vector, a
    frame's tensor). A component near zero carries the rounding of the 50 000 nT
    readings it comes from, in C++ and Python alike; per value it would be
    compared with nothing."""
    py = np.asarray(py, float).reshape(len(cpp), -1, group)
    cpp = np.asarray(cpp, float).reshape(py.shape)
    norm = np.linalg.norm(cpp, axis=2, keepdims=True)
    err = np.max(np.abs(py - cpp) / norm)
    assert err <= 1e-9, f"{what}: worst relative difference {err:.3g}"


@pytest.mark.parametrize("seed,method", [(3, "artificial"), (8, "artificial"),
                                         (5, "two-step")])
def test_apply_agrees_with_tensorcal_apply(run, tmp_path, seed, method):
    run(f"simulate --paper --out p.csv --seed {seed}")
    run(f"calibrate --postures p.csv --out c.json --method {method} --no-covariance",
        ok=(0, 3))
    run("apply --calibration c.json --postures p.csv --out corr.csv")
    cpp = pd.read_csv(tmp_path / "corr.csv", float_precision="round_trip")
    postures = tensorcal.read_postures(tmp_path / "p.csv")
    cal = tensorcal.Calibration.load(tmp_path / "c.json")
    assert cal.method == method
    out = cal.apply(tensorcal.raw_vectors(postures))
    n = len(postures)
    assert out["b"].shape == (n, 4, 3) and out.tensor.shape == (n, 3, 3)
    assert_close(out.b.reshape(n, 12), cpp[B_COLS], "b", group=3)
    assert_close(out.centre, cpp[["bo_x_nT", "bo_y_nT", "bo_z_nT"]], "centre", group=3)
    assert_close(out.tmi, cpp["tmi_nT"], "tmi")
    measured = np.column_stack([out.measured, out.tensor[:, 2, 2]])
    assert_close(measured, cpp[TENSOR_COLS + ["Bzz"]], "tensor", group=7)
    # The check has teeth: one scale factor off by 1e-7 is caught.
    data = json.loads(json.dumps(cal.data))
    data["sensors"][0]["cx"] *= 1 + 1e-7
    off = tensorcal.Calibration(data).apply(tensorcal.raw_vectors(postures))
    with pytest.raises(AssertionError):
        assert_close(off.b.reshape(n, 12), cpp[B_COLS], "b", group=3)
    # The calibration did something: raw vectors are far from the corrected ones.
    assert np.max(np.abs(tensorcal.raw_vectors(postures) - out.b)) > 10


def test_the_result_is_a_mapping_and_the_tensor_symmetric_and_trace_free(run, tmp_path):
    run("simulate --paper --out p.csv")
    run("calibrate --postures p.csv --out c.json --no-covariance")
    cal = tensorcal.Calibration.load(tmp_path / "c.json")
    raw = tensorcal.raw_vectors(tensorcal.read_postures(tmp_path / "p.csv"))
    out = cal.apply(raw)
    assert set(dict(out)) == {"b", "centre", "tmi", "tensor", "measured"}
    t = out["tensor"]
    np.testing.assert_allclose(t, np.transpose(t, (0, 2, 1)), rtol=0, atol=0)
    np.testing.assert_allclose(np.trace(t, axis1=1, axis2=2), 0, atol=1e-9)
    np.testing.assert_allclose(out["tmi"], np.linalg.norm(out["centre"], axis=1))
    one = cal.apply(raw[0])  # a single (4, 3) frame
    np.testing.assert_allclose(one["b"][0], out["b"][0], rtol=1e-15)


def ideal(tmp_path, **change):
    sensor = {k: 0.0 for k in tensorcal.calibration.PARAM_KEYS}
    sensor.update(cx=1.0, cy=1.0, cz=1.0)
    data = {"format": "tensorcal-calibration/1", "method": "artificial",
            "baseline_m": 0.5, "sensors": [dict(sensor, id=n) for n in range(1, 5)],
            "future_member": {"kept": True}}
    data.update(change)
    path = tmp_path / "ideal.json"
    path.write_text(json.dumps(data))
    return path


def test_ideal_sensors_leave_the_field_alone_and_unknown_members_are_kept(tmp_path):
    cal = tensorcal.Calibration.load(ideal(tmp_path))
    raw = np.random.default_rng(1).normal(0, 5e4, (10, 4, 3))
    out = cal.apply(raw)
    np.testing.assert_allclose(out.b, raw, rtol=1e-15)
    np.testing.assert_allclose(out.tensor[:, 0, 0], (raw[:, 0, 0] - raw[:, 1, 0]) / 0.5)
    assert cal.data["future_member"] == {"kept": True}


def test_bad_files_and_shapes_are_refused_with_the_file_named(tmp_path):
    with pytest.raises(ValueError, match="ideal.json: unknown format 'tensorcal-calibration/2'"):
        tensorcal.Calibration.load(ideal(tmp_path, format="tensorcal-calibration/2"))
    with pytest.raises(ValueError, match="must be an array of 4"):
        tensorcal.Calibration.load(ideal(tmp_path, sensors=[]))
    (tmp_path / "torn.json").write_text('{"format": "tensorcal-calibration/1"')
    with pytest.raises(ValueError, match="torn.json: not valid JSON"):
        tensorcal.Calibration.load(tmp_path / "torn.json")
    cal = tensorcal.Calibration.load(ideal(tmp_path))
    with pytest.raises(ValueError, match=r"shape \(N, 4, 3\), got \(5, 3, 4\)"):
        cal.apply(np.zeros((5, 3, 4)))
