"""Promises about the project itself: CI runs the README's command, the linter really runs."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def readme_commands():
    readme = (ROOT / "README.md").read_text()
    quick_start = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.*?)\n```", quick_start, re.S)


def test_quick_start_has_exactly_two_commands():
    commands = readme_commands()
    assert len(commands) == 2
    assert all("\n" not in c for c in commands)
    assert commands[0].endswith("catchmap demo")
    assert "pytest" in commands[1]


def test_ci_runs_the_readme_test_command():
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    assert readme_commands()[1] in ci_lines


def _ruff():
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.fail("ruff is not installed; it is part of the test extra")
    return ruff


def test_ruff_is_clean():
    result = subprocess.run(
        [_ruff(), "check", "src", "tests", "benchmarks", "scripts"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_really_applies_the_configured_rules(tmp_path):
    # A file with an unsorted import block (I), an unused import (F) and a NumPy legacy
    # random call (NPY): each selected rule family must report.
    bad = tmp_path / "bad.py"
    bad.write_text("import sys\nimport os\nimport numpy as np\n\nnp.random.seed(0)\n")
    result = subprocess.run(
        [_ruff(), "check", "--config", str(ROOT / "pyproject.toml"), "--no-cache", str(bad)],
        capture_output=True,
        text=True,
    )
    for code in ("I001", "F401", "NPY002"):
        assert code in result.stdout, result.stdout
