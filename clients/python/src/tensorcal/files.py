"""tensorcal's files as pandas DataFrames: the posture CSV (docs/formats.md#posture-csv),
the NDJSON stream files (docs/stream.md: `[stream] file`, `tensorcal replay --out`)
and the NetCDF-CF survey files (docs/netcdf.md).

Vectors and matrices are spread over columns with axis suffixes, the same in
every reader: ``b`` becomes ``b_x, b_y, b_z`` and ``G`` becomes ``G_xx`` ... ``G_zz``
(row first), so an NDJSON file and a NetCDF file of the same survey give the same
column names.
"""

from __future__ import annotations

import json
from typing import Any, Dict, List, Optional

AXES = ("x", "y", "z")


def _pandas():
    try:
        import pandas
    except ImportError as e:
        raise ImportError("the readers need pandas (Debian: python3-pandas)") from e
    return pandas


def _separator(first_record: str) -> str:
    """The posture reader's rule (formats/csv.h): the most frequent of , ; tab
    outside quotes in the first record, ',' on a tie."""
    counts = {",": 0, ";": 0, "\t": 0}
    quoted = False
    for c in first_record:
        if c == '"':
            quoted = not quoted
        elif not quoted and c in counts:
            counts[c] += 1
    if counts[";"] > counts[","] and counts[";"] >= counts["\t"]:
        return ";"
    if counts["\t"] > counts[","] and counts["\t"] > counts[";"]:
        return "\t"
    return ","


def read_postures(path):
    """A posture CSV as a DataFrame, one row per posture: comments skipped, a BOM,
    quotes, CRLF and ';' or tab separators accepted as tensorcal does."""
    pd = _pandas()
    with open(path, encoding="utf-8-sig", newline="") as f:
        first = next((ln for ln in f if ln.strip() and not ln.lstrip().startswith("#")), "")
    return pd.read_csv(path, sep=_separator(first), comment="#", encoding="utf-8-sig",
                       skipinitialspace=True, float_precision="round_trip")


def raw_vectors(postures):
    """The (N, 4, 3) raw vectors (nT) of a posture DataFrame, for Calibration.apply."""
    cols = [f"s{n}_{a}_nT" for n in range(1, 5) for a in AXES]
    return postures[cols].to_numpy(dtype=float).reshape(-1, 4, 3)


def _flatten(obj: Dict[str, Any]) -> Dict[str, Any]:
    row: Dict[str, Any] = {}
    for k, v in obj.items():
        if isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) and len(r) == 3
                                                        for r in v):
            for i, ai in enumerate(AXES):
                for j, aj in enumerate(AXES):
                    row[f"{k}_{ai}{aj}"] = v[i][j]
        elif isinstance(v, list) and len(v) == 3 and all(
                isinstance(x, (int, float)) for x in v):
            for i, a in enumerate(AXES):
                row[f"{k}_{a}"] = v[i]
        else:
            row[k] = v
    return row


def read_ndjson(path, cls: Optional[str] = "TENSOR"):
    """The lines of one class (None: every line, with a ``class`` column) of an
    NDJSON stream file as a DataFrame; ``time`` becomes a UTC datetime.

    Raises ValueError naming the file and line for a line that is not JSON."""
    pd = _pandas()
    rows: List[Dict[str, Any]] = []
    with open(path, encoding="utf-8") as f:
        for n, text in enumerate(f, 1):
            if not text.strip():
                continue
            try:
                obj = json.loads(text)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}:{n}: not a JSON line: {e}") from e
            if cls is not None and obj.get("class") != cls:
                continue
            if cls is not None:
                obj = {k: v for k, v in obj.items() if k != "class"}
            rows.append(_flatten(obj))
    df = pd.DataFrame.from_records(rows)
    if "time" in df:
        df["time"] = pd.to_datetime(df["time"], utc=True)
    return df


def _netcdf_columns(ds, obs: str, np) -> Dict[str, Any]:
    columns: Dict[str, Any] = {}
    for name, var in ds.variables.items():
        if not var.dimensions or var.dimensions[0] != obs or name == "time":
            continue
        data = var[:]
        if np.ma.isMaskedArray(data):  # fill values: NaN where a number can hold it
            numeric = data.dtype.kind in "fiu" and np.ma.count_masked(data) > 0
            data = data.astype(float).filled(np.nan) if numeric else np.ma.getdata(data)
        if data.ndim == 1:
            columns[name] = data
        elif data.ndim == 2 and data.shape[1] == 3:
            for i, a in enumerate(AXES):
                columns[f"{name}_{a}"] = data[:, i]
        elif data.ndim == 3 and data.shape[1:] == (3, 3):
            for i, ai in enumerate(AXES):
                for j, aj in enumerate(AXES):
                    columns[f"{name}_{ai}{aj}"] = data[:, i, j]
        else:
            for i in range(data.shape[1]):
                columns[f"{name}_{i}"] = data[:, i]
        _flag_columns(var, data, columns, name)
    return columns


def _flag_columns(var, data, columns: Dict[str, Any], name: str) -> None:
    """CF flag_masks + flag_meanings become one boolean column per flag."""
    masks = getattr(var, "flag_masks", None)
    meanings = getattr(var, "flag_meanings", None)
    if masks is None or meanings is None or data.ndim != 1:
        return
    for mask, meaning in zip(list(masks), str(meanings).split()):
        columns[f"{name}_{meaning}"] = (data.astype("int64") & int(mask)) != 0


def read_netcdf(path):
    """A NetCDF-CF trajectory file (docs/netcdf.md) as a DataFrame, one row per frame.

    Every variable along the time dimension becomes columns (vectors and 3x3
    matrices spread as in read_ndjson), fill values become NaN, ``time`` a UTC
    datetime, CF flags one boolean column each; the global attributes (the
    calibration in force, the rig's configuration) are in ``df.attrs``.
    Uses the netCDF4 module, or xarray when netCDF4 is missing."""
    pd = _pandas()
    try:
        import netCDF4
    except ImportError:
        netCDF4 = None
    if netCDF4 is None:
        try:
            import xarray
        except ImportError as e:
            raise ImportError("read_netcdf needs netCDF4 or xarray "
                              "(Debian: python3-netcdf4)") from e
        with xarray.open_dataset(path) as ds:
            df = ds.to_dataframe().reset_index()
            df.attrs.update(ds.attrs)
            return df
    import numpy as np
    with netCDF4.Dataset(path) as ds:
        if "time" not in ds.variables:
            raise ValueError(f"{path}: no 'time' variable: not a tensorcal survey file")
        tvar = ds.variables["time"]
        obs = tvar.dimensions[0]
        columns = {"time": _times(tvar, netCDF4, pd, np)}
        columns.update(_netcdf_columns(ds, obs, np))
        df = pd.DataFrame(columns)
        df.attrs.update({k: ds.getncattr(k) for k in ds.ncattrs()})
    return df


def _times(tvar, netCDF4, pd, np):
    values = np.ma.getdata(tvar[:]).astype(float)
    units = getattr(tvar, "units", "seconds since 1970-01-01T00:00:00Z")
    if units.split() in (["seconds", "since", "1970-01-01T00:00:00Z"],
                         ["seconds", "since", "1970-01-01", "00:00:00"],
                         ["seconds", "since", "1970-01-01", "00:00:00", "UTC"]):
        # The writer's units: whole seconds and the fraction apart, so the
        # nanoseconds do not round through a double of 1.8e18.
        whole = np.floor(values)
        ns = whole.astype("int64") * 1_000_000_000 + np.round((values - whole) * 1e9).astype(
            "int64")
        return pd.to_datetime(ns, unit="ns", utc=True)
    dates = netCDF4.num2date(values, units, getattr(tvar, "calendar", "standard"),
                             only_use_cftime_datetimes=False,
                             only_use_python_datetimes=True)
    return pd.to_datetime(list(dates), utc=True)


def read_targets(path):
    """A targets GeoJSON (``tensorcal targets``, ``replay --targets``, or the
    daemon's ``NAME.targets.geojson``) as a DataFrame: a row per target with lat,
    lon, its properties, and moment_east/north/up_Am2; ``time`` as UTC datetimes.

        t = tensorcal.read_targets("day.targets.geojson")
        t[["id", "lat", "lon", "depth_m", "sigma_depth_m", "dipolarity"]]
    """
    pd = _pandas()
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    if doc.get("type") != "FeatureCollection":
        raise ValueError(f"{path}: not a GeoJSON FeatureCollection")
    rows = []
    for k, feature in enumerate(doc.get("features", [])):
        try:
            lon, lat = feature["geometry"]["coordinates"][:2]
            props = dict(feature["properties"])
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{path}: feature {k + 1}: {e}") from None
        east, north, up = props.pop("moment_Am2", [None, None, None])
        rows.append({"lat": lat, "lon": lon, **props, "moment_east_Am2": east,
                     "moment_north_Am2": north, "moment_up_Am2": up})
    df = pd.DataFrame(rows)
    if "time" in df:
        df["time"] = pd.to_datetime(df["time"], utc=True)
    return df
