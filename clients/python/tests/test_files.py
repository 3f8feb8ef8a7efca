"""read_postures, read_ndjson and read_netcdf on files the tools and the test write."""

import json

import numpy as np
import pandas as pd
import pytest

import tensorcal


def spreadsheet(text: str, sep: str) -> bytes:
    """A posture CSV as a spreadsheet saves it: BOM, every field quoted, CRLF."""
    rows = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    out = "".join('"' + ln.replace(",", f'"{sep}"') + '"\r\n' for ln in rows)
    return b"\xef\xbb\xbf" + out.encode()


def test_read_postures_reads_spreadsheet_files_as_the_plain_one(run, tmp_path):
    run("simulate --paper --out p.csv")
    plain = tensorcal.read_postures(tmp_path / "p.csv")
    assert len(plain) == 183 and plain["posture"].tolist()[:3] == [1, 2, 3]
    for sep in (",", ";", "\t"):
        (tmp_path / "s.csv").write_bytes(spreadsheet((tmp_path / "p.csv").read_text(), sep))
        pd.testing.assert_frame_equal(tensorcal.read_postures(tmp_path / "s.csv"), plain)
    assert tensorcal.raw_vectors(plain).shape == (183, 4, 3)
    assert tensorcal.raw_vectors(plain)[0, 3, 2] == plain["s4_z_nT"][0]


def test_read_ndjson_of_a_replay_matches_the_lines(run, tmp_path, test_data):
    run(f"replay --capture {test_data}/sim-rig.tcap --calibration "
        f"{test_data}/sim-rig.calibration.json --decimate 10 --out s.ndjson")
    lines = [json.loads(ln) for ln in (tmp_path / "s.ndjson").read_text().splitlines()]
    tensors = [ln for ln in lines if ln["class"] == "TENSOR"]
    df = tensorcal.read_ndjson(tmp_path / "s.ndjson")
    assert len(df) == len(tensors) > 10
    assert str(df["time"].dtype) == "datetime64[ns, UTC]"
    assert df["time"].iloc[0] == pd.Timestamp(tensors[0]["time"])
    assert df["seq"].tolist() == [t["seq"] for t in tensors]
    assert df["b_y"].tolist() == [t["b"][1] for t in tensors]
    assert df["G_xz"].tolist() == [t["G"][0][2] for t in tensors]
    assert df["G_zx"].tolist() == [t["G"][2][0] for t in tensors]
    assert df["Byx"].tolist() == [t["Byx"] for t in tensors]
    assert "gap" in df and df["gap"].fillna(False).astype(bool).sum() >= 1  # the overrun
    every = tensorcal.read_ndjson(tmp_path / "s.ndjson", cls=None)
    assert len(every) == len(lines) and set(every["class"]) >= {"TENSOR", "TMI"}


def test_read_ndjson_names_the_line_that_is_not_json(tmp_path):
    (tmp_path / "bad.ndjson").write_text('{"class":"TENSOR","seq":1}\n{"class":\n')
    with pytest.raises(ValueError, match="bad.ndjson:2: not a JSON line"):
        tensorcal.read_ndjson(tmp_path / "bad.ndjson")


def write_survey(path, n=5):
    """A small survey file as docs/netcdf.md lays it out (CF 1.8 discrete
    sampling geometry, featureType trajectory): what read_netcdf is written against."""
    import netCDF4  # python3-netcdf4: a dependency of the tests, never skipped
    with netCDF4.Dataset(path, "w") as ds:
        ds.Conventions = "CF-1.8"
        ds.featureType = "trajectory"
        ds.calibration = '{"format": "tensorcal-calibration/1"}'
        ds.createDimension("obs", None)
        traj = ds.createVariable("trajectory", str, ())
        traj.cf_role = "trajectory_id"
        traj[...] = "survey-1"
        t = ds.createVariable("time", "f8", ("obs",))
        t.units, t.standard_name = "seconds since 1970-01-01T00:00:00Z", "time"
        t[:] = 1.8e9 + np.arange(n) * 0.05
        for name, std, units in (("lat", "latitude", "degrees_north"),
                                 ("lon", "longitude", "degrees_east"),
                                 ("alt", "height_above_reference_ellipsoid", "m")):
            v = ds.createVariable(name, "f8", ("obs",), fill_value=np.nan)
            v.standard_name, v.units = std, units
            v[:] = np.arange(n) + {"lat": 45.0, "lon": 7.0, "alt": 300.0}[name]
        ds.variables["lat"][2] = np.ma.masked  # no fix for frame 2
        for a in "xyz":
            v = ds.createVariable(f"b_{a}", "f8", ("obs",), fill_value=-9999.0)
            v.units, v.long_name = "nT", f"centre field, {a}"
            v[:] = np.arange(n) * 10.0 + ord(a)
        ds.createVariable("tmi", "f8", ("obs",))[:] = 55000.0 + np.arange(n)
        for i in "xyz":
            for j in "xyz":
                v = ds.createVariable(f"B{i}{j}", "f4", ("obs",), fill_value=np.float32(-9999))
                v.units = "nT m-1"
                v[:] = np.arange(n, dtype="f4") + 0.5
        fix = ds.createVariable("fix", "i1", ("obs",), fill_value=np.int8(-1))
        fix[:] = [3, 3, 0, 2, 3]
        flags = ds.createVariable("flags", "u1", ("obs",))
        flags.flag_masks = np.array([1, 2, 4], dtype="u1")
        flags.flag_meanings = "gap no_fix out_of_calibrated_range"
        flags[:] = [1, 0, 2, 4, 6]
        cal = ds.createVariable("calibration", str, ("obs",))
        for k in range(n):
            cal[k] = "2026-12-13T00:00:00Z"


def test_read_netcdf_gives_columns_named_as_read_ndjson(tmp_path):
    write_survey(tmp_path / "s.nc")
    df = tensorcal.read_netcdf(tmp_path / "s.nc")
    assert len(df) == 5
    # A double of 1.8e9 s holds the time to 0.24 µs: the reader must not lose more.
    want = pd.Timestamp("2027-01-15T08:00:00.05Z")
    assert abs(df["time"].iloc[1] - want) < pd.Timedelta(microseconds=1)
    assert np.isnan(df["lat"][2]) and df["lat"][3] == 48.0  # the fill value is NaN
    assert df["b_z"].tolist() == [ord("z") + 10.0 * k for k in range(5)]
    assert df["Bzy"].dtype == np.float32 and df["Bzy"][4] == 4.5
    assert df["fix"].tolist() == [3, 3, 0, 2, 3]
    assert df["flags_gap"].tolist() == [True, False, False, False, False]
    assert df["flags_no_fix"].tolist() == [False, False, True, False, True]
    assert df["flags_out_of_calibrated_range"].tolist() == [False] * 3 + [True] * 2
    assert df["calibration"][0] == "2026-12-13T00:00:00Z"
    assert df.attrs["featureType"] == "trajectory"
    assert json.loads(df.attrs["calibration"])["format"] == "tensorcal-calibration/1"


def test_read_netcdf_of_a_replay_matches_read_ndjson_of_the_same_replay(run, tmp_path,
                                                                      test_data):
    """The writer's real file (tensorcal replay --format netcdf), not a hand-made one."""
    for fmt, out in (("netcdf", "s.nc"), ("ndjson", "s.ndjson")):
        run(f"replay --capture {test_data}/sim-rig.tcap --calibration "
            f"{test_data}/sim-rig.calibration.json --decimate 10 --format {fmt} --out {out}")
    nc = tensorcal.read_netcdf(tmp_path / "s.nc")
    nd = tensorcal.read_ndjson(tmp_path / "s.ndjson")
    assert len(nc) == len(nd) > 10
    assert nc["seq"].tolist() == nd["seq"].tolist()
    # The line truncates to ms; the file's double holds 0.24 µs at this epoch.
    late = nc["time"] - nd["time"]
    assert (late > -pd.Timedelta(microseconds=1)).all()
    assert (late < pd.Timedelta(milliseconds=1)).all()
    for col in ("b_x", "b_y", "b_z", "tmi"):
        assert np.allclose(nc[col], nd[col], rtol=0, atol=0.5e-4 + 1e-9), col
    for i in "xyz":
        for j in "xyz":  # the file's nine B_ij are the line's G
            assert np.allclose(nc[f"B{i}{j}"], nd[f"G_{i}{j}"], rtol=2e-7, atol=0.5e-4)
    assert nc["flags_gap"].tolist() == nd["gap"].fillna(False).astype(bool).tolist()
    assert nc["flags_no_fix"].all() and nc["lat"].isna().all() and (nc["fix"] == 0).all()
    assert nc["calibration"].tolist() == nd["calibration"].tolist()
    assert nc.attrs["featureType"] == "trajectory" and nc.attrs["Conventions"] == "CF-1.8"
    assert json.loads(nc.attrs["calibration"])["format"] == "tensorcal-calibration/1"


def test_read_netcdf_refuses_a_file_without_time(tmp_path):
    import netCDF4
    with netCDF4.Dataset(tmp_path / "x.nc", "w") as ds:
        ds.createDimension("n", 2)
        ds.createVariable("v", "f8", ("n",))[:] = [1, 2]
    with pytest.raises(ValueError, match="x.nc: no 'time' variable"):
        tensorcal.read_netcdf(tmp_path / "x.nc")


def test_read_targets_gives_a_row_per_feature_with_its_properties(run, tmp_path):
    # A small survey over two buried targets, replayed with a calibration, located.
    (tmp_path / "s.toml").write_text(
        '[adc]\ndriver = "sim"\nrate_hz = 500\n'
        '[gnss]\ndriver = "sim"\nsim_line_length_m = 30\nsim_line_spacing_m = 2\n'
        '[[sim.target]]\nlat = 52.0000899\nlon = 5.0000146\ndepth_m = 0.7\n'
        'moment_Am2 = [0.3, 0.5, -0.8]\n'
        '[[sim.target]]\nlat = 52.0001979\nlon = 5.0000146\ndepth_m = 0.9\n'
        'moment_Am2 = [-0.5, 0.2, 0.9]\n')
    run("simulate --paper --seed 3 --out p.csv")
    run("calibrate --postures p.csv --out c.json")
    run("record-sim --config s.toml --seconds 31 --out s.tcap")
    run("replay --capture s.tcap --calibration c.json --format netcdf --out s.nc")
    run("targets --netcdf s.nc --out t.geojson")
    doc = json.loads((tmp_path / "t.geojson").read_text())
    t = tensorcal.read_targets(tmp_path / "t.geojson")
    assert len(t) == len(doc["features"]) == 2
    first = doc["features"][0]
    assert t["lon"][0] == first["geometry"]["coordinates"][0]
    assert t["depth_m"][0] == first["properties"]["depth_m"]
    assert t["moment_up_Am2"][0] == first["properties"]["moment_Am2"][2]
    assert str(t["time"].dtype) == "datetime64[ns, UTC]"
    assert abs(t["lat"][0] - 52.0000899) < 2e-6 and abs(t["depth_m"][0] - 0.7) < 0.1
    with pytest.raises(ValueError, match="not a GeoJSON FeatureCollection"):
        (tmp_path / "bad.geojson").write_text('{"type": "Feature"}')
        tensorcal.read_targets(tmp_path / "bad.geojson")
