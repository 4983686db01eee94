"""The documented installs (docs/python.md, "Install") work offline: pip into a fresh venv, and
cmake --install of the component python; `import axisid` then works from another folder."""
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

from conftest import BUILD, SOURCE

CMAKE = os.environ.get("AXISID_CMAKE", shutil.which("cmake") or "cmake")
CHECK = ("import axisid, numpy; m = axisid.Model.paper(); "
         "r = axisid.simulate(m, t=numpy.arange(100) * 1e-3, u=numpy.full(100, 300.0)); "
         "print(axisid.__file__, r.w[-1] > 0)")


def fresh_venv(path):
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(path)],
                   check=True)
    return path / "bin" / "python"


def run_outside(python, tmp_path, env=None):
    p = subprocess.run([str(python), "-c", CHECK], cwd=tmp_path, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": "", **(env or {})})
    assert p.returncode == 0, p.stderr
    return p.stdout.split()


@pytest.fixture
def clean_source_tree():
    """pip builds in the source folder (apps/python/build, axisid.egg-info): removed afterwards
    when this test made them."""
    made = [SOURCE / "apps/python/build", SOURCE / "apps/python/axisid.egg-info"]
    existed = [p.exists() for p in made]
    yield
    for p, was in zip(made, existed):
        if not was:
            shutil.rmtree(p, ignore_errors=True)


def test_pip_install_into_a_fresh_venv(tmp_path, clean_source_tree):
    python = fresh_venv(tmp_path / "venv")
    env = {**os.environ, "AXISID_CMAKE_BUILD_DIR": str(BUILD), "PYTHONPATH": ""}
    p = subprocess.run([str(python), "-m", "pip", "install", "--no-build-isolation", "--no-index",
                        "--no-deps", str(SOURCE / "apps/python")], env=env,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    where, ok = run_outside(python, tmp_path)
    assert where.startswith(str(tmp_path / "venv")) and ok == "True"
    site = pathlib.Path(where).parent
    assert (site / "__init__.pyi").exists() and (site / "py.typed").exists()


def test_cmake_install_of_the_python_component(tmp_path):
    prefix = tmp_path / "prefix"
    p = subprocess.run([CMAKE, "--install", str(BUILD), "--component", "python", "--prefix",
                        str(prefix)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    site = next(prefix.glob("**/axisid/__init__.py")).parent.parent
    python = fresh_venv(tmp_path / "venv")
    (pathlib.Path(next((tmp_path / "venv/lib").glob("python3*/site-packages")))
     / "axisid-prefix.pth").write_text(str(site) + "\n")
    where, ok = run_outside(python, tmp_path)
    assert where.startswith(str(prefix)) and ok == "True"
