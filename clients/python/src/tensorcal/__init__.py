"""Python client for tensorcal: the daemon's stream, its files, and calibrations.

    from tensorcal import Stream, Calibration, read_ndjson, read_netcdf
    with Stream("127.0.0.1", 4850) as s:
        for line in s:                    # tensorcal.stream.Tensor, Tmi, Status, ...
            ...
    cal = Calibration.load("calibration.json")
    out = cal.apply(raw)                  # raw: (N, 4, 3) in nT
    out["tensor"], out.tmi                # (N, 3, 3) nT/m, (N,) nT
    targets = read_targets("day.targets.geojson")   # a row per buried target

Only the standard library is needed to import the package and read the stream;
`Calibration.apply` needs numpy, the readers pandas (and netCDF4 or xarray).
"""

from tensorcal.calibration import Applied, Calibration, SensorParams
from tensorcal.files import (raw_vectors, read_ndjson, read_netcdf, read_postures,
                             read_targets)
from tensorcal.stream import Stream, parse_line

__all__ = [
    "Applied",
    "Calibration",
    "SensorParams",
    "Stream",
    "parse_line",
    "raw_vectors",
    "read_ndjson",
    "read_netcdf",
    "read_postures",
    "read_targets",
]
__version__ = "0.1.0"
