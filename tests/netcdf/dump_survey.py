#!/usr/bin/env python3
"""Prints a NetCDF survey file as one JSON object, read with Python's netCDF4 (an
independent reader of what tensorcal's writer wrote): the global attributes,
and per variable along obs its values (fill values as null). For the C++ tests
that kill the daemon or write frames in-process (tests/netcdf_test.cc).

    dump_survey.py FILE
"""

import json
import math
import sys

import netCDF4
import numpy as np


def values(var):
    data = var[:]
    if var.dtype == "S1" or data.dtype.kind in "SU":
        return [str(v) for v in np.ma.getdata(data).tolist()]
    mask = np.ma.getmaskarray(data)
    plain = np.ma.getdata(data).tolist()
    return [None if m or (isinstance(v, float) and math.isnan(v)) else v
            for v, m in zip(plain, mask.tolist())]


def main() -> int:
    with netCDF4.Dataset(sys.argv[1]) as ds:
        out = {"attrs": {k: str(ds.getncattr(k)) for k in ds.ncattrs()}, "vars": {},
               "var_attrs": {}}
        for name, var in ds.variables.items():
            out["var_attrs"][name] = {k: str(var.getncattr(k)) for k in var.ncattrs()}
            if var.dimensions[:1] == ("obs",):
                out["vars"][name] = values(var)
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
