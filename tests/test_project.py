"""Promises about the project itself: CI runs the README's command, the linter really runs."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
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


def test_the_dependencies_are_ranges_and_the_constraints_pin_each_inside_them():
    import tomllib

    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            pins[canonicalize_name(name)] = version.strip()
    extras = project["optional-dependencies"].values()
    declared = project["dependencies"] + [r for extra in extras for r in extra]
    for requirement in map(Requirement, declared):
        if requirement.name == "catchmap":
            continue  # the test extra's own Ray extra
        assert not any(spec.operator == "==" for spec in requirement.specifier), requirement
        pinned = pins.get(canonicalize_name(requirement.name))
        assert pinned is not None, f"{requirement.name} is not in constraints.txt"
        assert requirement.specifier.contains(pinned), (requirement, pinned)
    assert all("-c constraints.txt" in command for command in readme_commands())


def test_a_plain_install_carries_the_core_and_every_file_the_package_reads(tmp_path):
    """A non-editable install (the quick start's first command) is the wheel the build
    backend makes: it must hold the compiled core and every file of the package (C
    compiled at first use, the arm's URDF, the shipped mappings, the report's script)."""
    import zipfile

    pytest.importorskip("scikit_build_core")  # the test extra has the build backend
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(tmp_path), str(ROOT)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    (wheel,) = tmp_path.glob("catchmap-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert any(n.startswith("catchmap/_core.") and n.endswith(".so") for n in names)
    if shutil.which("git") is None:
        pytest.skip("no git: the package's files are the ones git tracks")
    files = ["git", "ls-files", "src/catchmap"]
    tracked = subprocess.run(files, cwd=ROOT, capture_output=True, text=True).stdout.split()
    gone = subprocess.run([*files, "--deleted"], cwd=ROOT, capture_output=True, text=True)
    tracked = sorted(set(tracked) - set(gone.stdout.split()))
    if not tracked:
        pytest.skip("not a git checkout")
    missing = [p for p in tracked if p.removeprefix("src/") not in names]
    assert not missing, f"not in the wheel: {missing}"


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


SRC = ROOT / "src" / "catchmap"
MAX_FUNCTION_LINES = 60
STAGES = ("arm", "ball", "perception", "mapping", "control", "learning", "sim", "evaluation")


def _functions():
    import ast

    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                yield path, node


def _length_without_docstring(node) -> int:
    import ast

    first = min([d.lineno for d in node.decorator_list] + [node.lineno])
    length = node.end_lineno - first + 1
    head = node.body[0]
    if isinstance(head, ast.Expr) and isinstance(head.value, ast.Constant):
        if isinstance(head.value.value, str):
            length -= head.end_lineno - head.lineno + 1
    return length


def test_no_function_is_longer_than_sixty_lines():
    long = [
        f"{path.relative_to(SRC)}:{node.lineno} {node.name} ({n} lines)"
        for path, node in _functions()
        if (n := _length_without_docstring(node)) > MAX_FUNCTION_LINES
    ]
    assert not long, long


def test_the_length_check_counts_a_long_function(tmp_path):
    import ast

    body = "\n".join(f"    x{k} = {k}" for k in range(61))
    node = ast.parse(f'def f():\n    """Doc\n    string."""\n{body}\n').body[0]
    assert _length_without_docstring(node) == 62


def test_one_subpackage_per_stage():
    for stage in (*STAGES, "outputs"):
        assert (SRC / stage / "__init__.py").is_file(), stage


def _imported_stages(path: Path) -> set[str]:
    import ast

    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "catchmap" and len(parts) > 1:
                found.add(parts[1])
    return found


def test_the_realtime_path_does_not_import_offline_work():
    # What runs at 1 kHz (perception, mapping, control) and what it stands on (arm, ball)
    # must not depend on learning, campaigns or outputs; only perception forms images of
    # the simulated scene.
    offline = {"learning", "evaluation", "outputs"}
    allowed_sim = {"perception"}
    for stage in ("arm", "ball", "perception", "mapping", "control"):
        for path in (SRC / stage).rglob("*.py"):
            imported = _imported_stages(path)
            assert not imported & offline, (path, imported & offline)
            if stage not in allowed_sim:
                assert "sim" not in imported, path


def test_import_catchmap_is_cheap_and_gives_the_core_nouns():
    code = (
        "import sys, catchmap\n"
        "heavy = [m for m in ('mujoco', 'pinocchio', 'casadi') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "for name in catchmap.__all__: getattr(catchmap, name)\n"
        "from catchmap import Controller, CatchController, HoldPose\n"
        "assert issubclass(CatchController, Controller) and issubclass(HoldPose, Controller)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_the_readme_controller_example_runs_through_the_protocol():
    readme = (ROOT / "README.md").read_text()
    (example,) = re.findall(r"```python\n(.*?)\n```", readme, re.S)
    namespace: dict = {}
    exec(compile(example, "README example", "exec"), namespace)
    record = namespace["record"]
    assert not record.success and record.reason == "missed"
    assert np.isnan(record.t_catch_s)
    summaries = namespace["comparison"].summaries
    assert summaries["freeze"].success_rate == 0.0 and summaries["direct"].success_rate == 1.0
    from catchmap.control.registry import CONTROLLERS

    del CONTROLLERS["freeze"]
