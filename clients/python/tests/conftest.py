"""Shared fixtures: the binaries under test (passed by run_tests.py, i.e. CTest)
and a helper to run them as an operator would."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "clients", "python", "src"))


def _binary(env: str, default: str) -> str:
    path = os.environ.get(env, os.path.join(ROOT, "build", default))
    if not os.access(path, os.X_OK):
        pytest.fail(f"{path} is not built; run the suite through CTest "
                    f"(ctest --test-dir build -R PythonClient) or set {env}")
    return path


@pytest.fixture(scope="session")
def tensorcal_bin() -> str:
    return _binary("TENSORCAL_CLI", "cli/tensorcal")


@pytest.fixture(scope="session")
def tensorcald_bin() -> str:
    return _binary("TENSORCALD", "daemon/tensorcald")


@pytest.fixture
def run(tensorcal_bin, tmp_path):
    """run("simulate --paper --out p.csv") in tmp_path; fails the test on a non-zero
    exit, with the command's output in the message."""

    def _run(args: str, ok=(0,)):
        r = subprocess.run([tensorcal_bin, *args.split()], cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode in ok, f"tensorcal {args}: exit {r.returncode}\n{r.stderr}"
        return r

    return _run


@pytest.fixture(scope="session")
def test_data() -> str:
    return os.path.join(ROOT, "tests", "data")
