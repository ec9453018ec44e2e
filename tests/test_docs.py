"""The docs site builds with every link and reference resolved (`mkdocs build --strict`)."""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_site_builds_strictly(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "site" / "rivals" / "index.html").is_file()
    assert "InterceptController" in (tmp_path / "site" / "api" / "index.html").read_text()


def test_the_readme_stays_one_page_and_its_links_resolve():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    import re

    for target in re.findall(r"\]\(([^)#:]+)\)", readme):
        assert (ROOT / target).exists(), target


def test_the_results_page_is_generated_from_its_json():
    """docs/results.md is what scripts/tables/results_page.py writes from docs/results/:
    a table there was generated, not typed."""
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "tables" / "results_page.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_table_command_prints_a_campaigns_results_and_refuses_a_bad_file(tmp_path, capsys):
    from catchmap.cli import main

    results = ROOT / "docs" / "results" / "paper-heldout-stereo.json"
    assert main(["table", str(results)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("| controller | n | caught (95% CI)")
    assert "| `intercept` | 100 |" in out and "seed 5001" in out
    bad = tmp_path / "bad.json"
    bad.write_text('{"controllers": {}}')
    assert main(["table", str(bad), "--out", str(tmp_path / "t.md")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("catchmap table: error: ") and "\n" not in err
    assert not (tmp_path / "t.md").exists()


def test_the_table_command_puts_several_campaigns_in_one_table_and_tallies_safety(capsys):
    """Several results files: one row per campaign and controller (as the docs' family by
    vision tables); --safety: the safety campaign's tally with its row for all."""
    from catchmap.cli import main

    files = [ROOT / "docs" / "results" / f"paper-heldout-{v}.json" for v in ("ideal", "stereo")]
    assert main(["table", *map(str, files)]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = [line for line in out if line.startswith("| paper")]
    ideal = [r for r in rows if r.startswith("| paper, ideal |")]
    stereo = [r for r in rows if r.startswith("| paper, stereo, 1000 fps |")]
    assert min(len(ideal), len(stereo)) >= 2 and len(rows) == len(ideal) + len(stereo)
    assert all(" | – | " in r for r in ideal)  # no estimate with ideal vision
    assert all(re.search(r"\| \d+\.\d / \d+\.\d \|", r) for r in stereo)
    assert main(["table", "--safety", *map(str, files)]) == 0
    out = capsys.readouterr().out.splitlines()
    tally = [line.split(" | ") for line in out if line.startswith("| ")][1:]
    campaigns = [r for r in tally if r[0] != "| all"]
    for controller in {r[1] for r in campaigns}:  # a row for all of each controller's throws
        total = [r for r in tally if r[0] == "| all" and r[1] == controller]
        n = sum(int(r[2]) for r in campaigns if r[1] == controller)
        assert len(total) == 1 and int(total[0][2]) == n
