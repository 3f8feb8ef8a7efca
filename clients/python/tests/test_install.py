"""`pip install clients/python` works and installs a package that imports."""

import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def test_pip_installs_the_package_from_the_repository(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(os.path.dirname(HERE), src,
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
    # No network here: the build backend (setuptools) is the one installed.
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-build-isolation",
                        "--no-deps", "--no-index", "--target", str(tmp_path / "site"),
                        str(src)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    code = ("import tensorcal, sys; assert tensorcal.__file__.startswith(sys.argv[1]); "
            "print(tensorcal.__version__, tensorcal.Stream.__name__, "
            "tensorcal.Calibration.load.__name__)")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "site")],
                       env={**os.environ, "PYTHONPATH": str(tmp_path / "site")},
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["0.1.0", "Stream", "load"]
