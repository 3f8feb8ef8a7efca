#!/usr/bin/env python3
"""Runs the Python client's pytest suite for CTest (tests/CMakeLists.txt).

    python3 clients/python/run_tests.py --tensorcal build/cli/tensorcal \
        --tensorcald build/daemon/tensorcald [pytest arguments]

Exits 77 (CTest's SKIP_RETURN_CODE) only when numpy or pandas is missing, the two
things the client treats as optional; a missing pytest or netCDF4 is a failure.
"""

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tensorcal", required=True, help="the tensorcal binary under test")
    ap.add_argument("--tensorcald", required=True, help="the tensorcald binary under test")
    args, rest = ap.parse_known_args()
    for module in ("numpy", "pandas"):
        try:
            __import__(module)
        except ImportError:
            print(f"SKIP: {module} is missing (Debian: python3-{module})")
            return 77
    import pytest  # noqa: E402  (its absence must fail, not skip)

    os.environ["TENSORCAL_CLI"] = os.path.abspath(args.tensorcal)
    os.environ["TENSORCALD"] = os.path.abspath(args.tensorcald)
    sys.dont_write_bytecode = True  # keep the source tree clean
    sys.path.insert(0, os.path.join(HERE, "src"))
    return pytest.main([os.path.join(HERE, "tests"), "-p", "no:cacheprovider", "-q",
                        "-rs", *rest])


if __name__ == "__main__":
    sys.exit(main())
