"""The NetCDF-CF files of `tensorcal replay --format netcdf` (docs/netcdf.md), read
back with an independent reader (Python's netCDF4) and checked against the
NDJSON and CSV outputs of the same replay; CTest runs it with pytest
(tests/CMakeLists.txt: NetcdfFiles)."""

import csv
import json
import os
import subprocess

import netCDF4
import numpy as np
import pytest

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
CAPTURE = os.path.join(DATA, "sim-rig.tcap")
CALIBRATION = os.path.join(DATA, "sim-rig.calibration.json")
AXES = "xyz"


def tensorcal(*args, ok=(0,), cwd=None):
    r = subprocess.run([os.environ["TENSORCAL_CLI"], *args], cwd=cwd, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode in ok, f"tensorcal {' '.join(args)}: exit {r.returncode}\n{r.stderr}"
    return r


def replay(tmp_path, fmt, decimate="10", name=None):
    out = tmp_path / (name or f"s.{fmt}")
    tensorcal("replay", "--capture", CAPTURE, "--calibration", CALIBRATION, "--decimate",
              decimate, "--format", fmt, "--out", str(out))
    return out


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    lines = [json.loads(ln) for ln in replay(tmp, "ndjson").read_text().splitlines()]
    tensors = [ln for ln in lines if ln["class"] == "TENSOR"]
    with open(replay(tmp, "csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    return tensors, replay(tmp, "netcdf", name="s.nc"), rows


def test_every_frame_is_in_the_file_with_the_ndjson_values(outputs):
    tensors, nc, _ = outputs
    with netCDF4.Dataset(nc) as ds:
        assert len(ds.dimensions["obs"]) == len(tensors) > 10
        assert ds["seq"][:].tolist() == [t["seq"] for t in tensors]
        for a, axis in enumerate(AXES):  # printed with 4 decimals, stored as doubles
            got = ds[f"b_{axis}"][:]
            assert np.max(np.abs(got - [t["b"][a] for t in tensors])) <= 0.5e-4 + 1e-9
        assert np.max(np.abs(ds["tmi"][:] - [t["tmi"] for t in tensors])) <= 0.5e-4 + 1e-9
        for i, ai in enumerate(AXES):  # stored as floats: 4 decimals or 7 digits
            for j, aj in enumerate(AXES):
                got = ds[f"B{ai}{aj}"][:].astype(float)
                want = np.array([t["G"][i][j] for t in tensors])
                assert np.all(np.abs(got - want) <= 0.5e-4 + 1.2e-7 * np.abs(want))
        assert ds["calibration"][:].tolist() == [t["calibration"] for t in tensors]


def test_times_are_the_frames_utc_to_the_printed_millisecond(outputs):
    tensors, nc, _ = outputs
    with netCDF4.Dataset(nc) as ds:
        t = ds["time"]
        assert t.units == "seconds since 1970-01-01 00:00:00 UTC"
        assert t.standard_name == "time" and t.calendar == "standard"
        dates = netCDF4.num2date(t[:], t.units, only_use_cftime_datetimes=False,
                                 only_use_python_datetimes=True)
        for d, tensor in zip(dates, tensors):  # the line truncates to milliseconds
            printed = d.strftime("%Y-%m-%dT%H:%M:%S.") + f"{d.microsecond // 1000:03d}Z"
            assert printed == tensor["time"]
        assert np.all(np.diff(t[:]) > 0)  # a trajectory's times increase


def test_no_position_gives_fill_values_and_flags_say_why(outputs):
    tensors, nc, _ = outputs
    with netCDF4.Dataset(nc) as ds:
        for name in ("lat", "lon", "alt", "temperature", "gnss_age"):
            assert np.ma.count_masked(ds[name][:]) == len(tensors), name
        assert ds["fix"][:].tolist() == [0] * len(tensors)
        flags = ds["flags"]
        assert flags.flag_meanings.split() == ["gap", "no_fix", "out_of_calibrated_range",
                                               "stale_fix"]
        masks = dict(zip(flags.flag_meanings.split(), flags.flag_masks.tolist()))
        values = flags[:].astype(int)
        assert [bool(v & masks["gap"]) for v in values] == [bool(t.get("gap")) for t in tensors]
        assert sum(bool(v & masks["gap"]) for v in values) >= 1  # the capture's overrun
        assert all(v & masks["no_fix"] for v in values)
        assert not any(v & masks["out_of_calibrated_range"] for v in values)


def test_cf_attributes_of_a_trajectory_file(outputs):
    _, nc, _ = outputs
    with netCDF4.Dataset(nc) as ds:
        assert ds.Conventions == "CF-1.8" and ds.featureType == "trajectory"
        roles = [v for v in ds.variables.values() if getattr(v, "cf_role", "") == "trajectory_id"]
        assert len(roles) == 1 and roles[0][:].tobytes().decode() == "sim-rig"
        with open(CALIBRATION) as f:
            cal = json.load(f)
        assert json.loads(ds.calibration)["created"] == cal["created"]
        assert json.loads(ds.calibration)["format"] == "tensorcal-calibration/1"
        assert ds.calibration_id == cal["created"]
        rig = json.loads(ds.rig)  # the capture's rig: its channel map and baseline
        assert len(rig["channel_of"]) == 12 and rig["baseline_m"] > 0
        obs = [v for v in ds.variables.values() if v.dimensions[:1] == ("obs",)]
        assert len(obs) >= 20
        for v in obs:
            assert hasattr(v, "long_name"), v.name
            if v.dtype != "S1":
                assert hasattr(v, "_FillValue"), v.name
        want = {"lat": ("latitude", "degrees_north"), "lon": ("longitude", "degrees_east"),
                "alt": ("altitude", "m")}
        for name, (std, units) in want.items():
            assert (ds[name].standard_name, ds[name].units) == (std, units)
        for name in ("b_x", "tmi", "Bxx", "Bzy", "temperature"):
            assert ds[name].coordinates == "time lat lon alt" and ds[name].units
        assert ds["Bxy"].units == "nT m-1" and ds["b_z"].units == "nT"


def test_csv_has_the_same_frames_to_the_printed_digits(outputs):
    tensors, _, rows = outputs
    assert len(rows) == len(tensors)
    for row, t in zip(rows, tensors):
        assert int(row["seq"]) == t["seq"] and row["time"] == t["time"]
        assert [float(row[f"b_{a}"]) for a in AXES] == t["b"]
        assert float(row["Bzx"]) == t["G"][2][0] and float(row["tmi"]) == t["tmi"]
        assert row["lat"] == "" and row["fix"] == "0"
        assert int(row["flags"]) & 1 == bool(t.get("gap"))
        assert row["calibration"] == t["calibration"]


def test_bad_arguments_are_refused_with_the_reason(tmp_path):
    r = tensorcal("replay", "--capture", CAPTURE, "--format", "hdf", "--out", "x", ok=(1,),
                  cwd=tmp_path)
    assert "--format hdf: expected ndjson, csv or netcdf" in r.stderr
    r = tensorcal("replay", "--capture", CAPTURE, "--format", "netcdf", ok=(1,), cwd=tmp_path)
    assert "needs --out FILE" in r.stderr
    bad = str(tmp_path / "no-such-dir" / "s.nc")
    r = tensorcal("replay", "--capture", CAPTURE, "--format", "netcdf", "--out", bad, ok=(1,))
    assert "no-such-dir/s.nc.part" in r.stderr and not os.path.exists(bad)
