"""Shared fixtures of the Python tests (run by ctest: tests/CMakeLists.txt sets PYTHONPATH to
build/python and AXISID_BINARY, AXISID_SOURCE_DIR, AXISID_SHARED_DIR, AXISID_BUILD_DIR)."""
import json
import math
import os
import pathlib
import subprocess

import pytest

SOURCE = pathlib.Path(os.environ.get("AXISID_SOURCE_DIR", pathlib.Path(__file__).parents[2]))
SHARED = pathlib.Path(os.environ.get("AXISID_SHARED_DIR", SOURCE.parent / "shared"))
BINARY = pathlib.Path(os.environ.get("AXISID_BINARY", SOURCE / "build/apps/axisid"))
BUILD = pathlib.Path(os.environ.get("AXISID_BUILD_DIR", SOURCE / "build"))
DEG = math.pi / 180.0  # the CLI's degree factor (std::numbers::pi / 180)

EMPS_MAT = SHARED / "datasets/emps/DATA_EMPS.mat"
EMPS_MAP = "u=vir,q=qm,q_ref=qg"


def cli(*args, expect=0):
    """Runs the axisid binary; returns (stdout, stderr); checks the exit code."""
    p = subprocess.run([str(BINARY), *map(str, args)], capture_output=True, text=True)
    assert p.returncode == expect, f"axisid {' '.join(map(str, args))}: {p.returncode}\n{p.stderr}"
    return p.stdout, p.stderr


def cli_json(*args):
    out, _ = cli(*args, "--json")
    return json.loads(out)


@pytest.fixture
def emps_mat():
    if not EMPS_MAT.exists():
        pytest.skip("../shared/datasets/emps/DATA_EMPS.mat not present")
    return EMPS_MAT
