"""A non-editable install works: the wheel carries its run-time data (the master-curve tables).

The test builds the project's wheel, installs it without dependencies into a fresh
virtual environment (the dependencies come from this environment's site-packages,
put on that environment's path by a .pth file, which does not bring the editable
install along), and runs `rippljax simulate --json` and `rippljax fit` from a
directory outside the checkout.
"""

import json
import os
import pathlib
import shutil
import site
import subprocess
import sys
import sysconfig

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _can_build_here() -> bool:
    """Whether this environment can build a wheel itself (setuptools >= 70.1 has bdist_wheel; else `wheel`)."""
    try:
        import setuptools
    except ImportError:
        return False
    major_minor = tuple(int(x) for x in setuptools.__version__.split(".")[:2])
    if major_minor >= (70, 1):
        return True
    try:
        import wheel  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    build = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(tmp / "dist"), str(ROOT)]
    if _can_build_here():
        build.insert(4, "--no-build-isolation")  # no need to fetch the build backend
    subprocess.run(build, check=True, capture_output=True, text=True, cwd=tmp, timeout=600)
    wheel = next((tmp / "dist").glob("rippljax-*.whl"))
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", str(wheel)],
                   check=True, capture_output=True, text=True, timeout=300)
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             check=True, capture_output=True, text=True).stdout.strip()
    ours = {sysconfig.get_paths()["purelib"], *site.getsitepackages()}
    (pathlib.Path(purelib) / "dependencies.pth").write_text("\n".join(sorted(ours)) + "\n")
    work = tmp / "elsewhere"
    work.mkdir()
    shutil.copy(ROOT / "data" / "synthetic_velocity_series.csv", work / "series.csv")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return venv, work, env


def run(installed, *args):
    venv, work, env = installed
    return subprocess.run([str(venv / "bin" / "rippljax"), *args], capture_output=True, text=True, cwd=work, env=env,
                          timeout=900)


def test_the_installed_package_is_the_wheel_not_the_checkout(installed):
    venv, work, env = installed
    where = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "import rippljax, rippljax.master as m; print(rippljax.__file__); "
                            "print(m.master_curves('1d').source)"],
                           capture_output=True, text=True, cwd=work, env=env, check=True).stdout.split()
    assert all(str(venv) in path for path in where), where
    assert str(ROOT) not in " ".join(where)


def test_simulate_json_from_the_wheel(installed):
    result = run(installed, "simulate", "--json", "--length", "2")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["rippled"] is True and 200.0 < out["wavelength_nm"] < 260.0


def test_fit_from_the_wheel(installed):
    result = run(installed, "fit", "series.csv", "--json", "--quiet")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["model"] == "one_load" and out["N_nm_s"]["value"] == pytest.approx(80.0, rel=0.05)
