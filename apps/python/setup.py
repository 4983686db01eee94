"""Builds the extension axisid._axisid with the project's CMake (pyproject.toml beside this file
declares the package). Offline: nothing is downloaded; CMake, pybind11-dev and the libraries'
Debian packages must be installed (.ci/deps.sh).

Environment:
  AXISID_CMAKE_BUILD_DIR  an existing, configured build folder of the project (e.g. build/):
                          its target axisid_python is built there and copied (fast: only what
                          is out of date is rebuilt); without it a private build folder
                          under setuptools' build_temp is configured with tests, benchmarks and
                          installation off.
  AXISID_BUILD_JOBS       parallel build jobs (default 2).
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent  # the repository: CMakeLists.txt, libaxis/, libident/, apps/


def project_version():
    text = (ROOT / "CMakeLists.txt").read_text()
    return re.search(r"project\(axisid VERSION ([0-9.]+)", text).group(1)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        target = pathlib.Path(self.get_ext_fullpath(ext.name)).resolve()
        jobs = os.environ.get("AXISID_BUILD_JOBS", "2")
        given = os.environ.get("AXISID_CMAKE_BUILD_DIR")
        if given:
            build = pathlib.Path(given).resolve()
        else:
            build = pathlib.Path(self.build_temp).resolve() / "cmake"
            subprocess.check_call([
                "cmake", "-S", str(ROOT), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                f"-DPython3_EXECUTABLE={sys.executable}", "-DAXISID_BUILD_PYTHON=ON",
                "-DAXISID_BUILD_TESTS=OFF", "-DAXISID_BUILD_BENCH=OFF", "-DAXISID_INSTALL=OFF"])
        subprocess.check_call(["cmake", "--build", str(build), "--target", "axisid_python",
                               "-j", jobs])
        suffix = self.get_ext_filename("_axisid").split("_axisid", 1)[1]
        built = build / "python" / "axisid" / ("_axisid" + suffix)
        if not built.exists():
            sys.exit(f"axisid: {built} was not built (a build folder for another Python?)")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(built, target)


setup(
    version=project_version(),
    packages=["axisid"],
    package_data={"axisid": ["__init__.pyi", "py.typed"]},
    ext_modules=[Extension("axisid._axisid", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    zip_safe=False,
)
