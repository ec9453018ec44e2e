"""The core as a C++ library of its own: CMake builds it and its check programs with no
Python in the loop (as a robot's program would link it), and they pass: the flight is the
parabola; the filter follows a deflected noisy flight allocating nothing."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CHECKS = ("flight_check", "estimator_check")


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    if shutil.which("cmake") is None:
        pytest.skip("no cmake")
    root, build = Path(__file__).parents[1], tmp_path_factory.mktemp("core") / "build"
    # Eigen's headers: the cmeel-eigen wheel's, found as a user would (`python -m cmeel cmake`,
    # a search path of the environment's form, `:` between prefixes).
    prefix = subprocess.run(
        [sys.executable, "-m", "cmeel", "cmake"], capture_output=True, text=True, check=True
    ).stdout.strip()
    env = {**os.environ, "CMAKE_PREFIX_PATH": prefix}
    for command in (
        ["cmake", "-S", str(root), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release"],
        ["cmake", "--build", str(build), "--target", *CHECKS],
    ):
        done = subprocess.run(command, capture_output=True, text=True, env=env)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return build


def _run(build: Path, name: str) -> dict:
    run = subprocess.run([str(build / name)], capture_output=True, text=True)
    line = json.loads(run.stdout)
    assert run.returncode == 0 and line["success"] is True, line
    return line


def test_the_core_flies_the_parabola_without_python(build):
    assert _run(build, "flight_check")["samples"] == 801


def test_the_core_filter_allocates_nothing_and_follows_a_deflection(build):
    line = _run(build, "estimator_check")
    assert line["allocations"] == 0 and line["manoeuvres"] == 1 and line["error_m"] < 0.01
