"""`catchmap report`: the HTML report opened from disk in a real browser (Debian's Chromium,
driven by Playwright): no console error, nothing fetched from a network, the JSON's
numbers on the page, the table filtered, the replay advancing when played."""

import json
import re
import shutil
from pathlib import Path

import pytest

from catchmap.__main__ import main

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
needs_chromium = pytest.mark.skipif(
    not Path(CHROMIUM).exists(), reason="Debian's chromium is not installed (.ci/run installs it)"
)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Five `late` throws (some caught, some missed) through eval, and their report."""
    folder = tmp_path_factory.mktemp("report")
    results = folder / "late.json"
    args = ["--scenario", "late", "--n", "5", "--seed", "3", "--vision", "ideal"]
    assert main(["eval", *args, "--workers", "1", "--json", str(results)]) == 0
    assert main(["report", str(results), "--out", str(folder / "page"), "--replays", "2"]) == 0
    return json.loads(results.read_text()), folder / "page"


def open_page(browser_page, path: Path):
    """Open ``path`` from disk; returns (console errors, requests that left the disk)."""
    errors, remote = [], []
    browser_page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    browser_page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r):
        if r.request.url.startswith("file://"):
            r.continue_()
        else:
            remote.append(r.request.url)
            r.abort()

    browser_page.route("**/*", route)
    browser_page.goto(path.as_uri())
    browser_page.wait_for_selector("body[data-ready='1']", timeout=10_000)
    return errors, remote


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        launched = p.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
        )
        yield launched
        launched.close()


@needs_chromium
def test_the_report_shows_the_json_and_its_replay_plays(campaign, browser):
    doc, page_dir = campaign
    page = browser.new_page()
    errors, remote = open_page(page, page_dir / "index.html")
    assert errors == [] and remote == []
    cell = page.locator("#summary td.success").first
    assert float(cell.get_attribute("data-success")) == doc["success_rate"]
    assert cell.inner_text() == f"{100 * doc['success_rate']:.1f}%"
    assert page.locator("#throws").get_attribute("data-rows") == str(len(doc["throws"]))
    shown = page.evaluate(
        "() => Array.from(document.querySelectorAll('#throws tbody tr'))"
        ".map(tr => Array.from(tr.children).map(td => td.textContent))"
    )
    expected = [
        [t["name"], "caught" if t["success"] else "missed", _mm(t["pos_error_m"])]
        for t in doc["throws"]
    ]
    assert [[row[1], row[2], row[4]] for row in shown] == expected  # throw, outcome, error
    missed = sum(not t["success"] for t in doc["throws"])
    page.select_option("#filter-outcome", "missed")
    assert page.locator("#throws").get_attribute("data-rows") == str(missed)
    assert page.locator("#throws tbody tr").count() == missed
    page.locator("#throws th[data-key='error_mm']").click()  # sorting keeps the rows
    assert page.locator("#throws tbody tr").count() == missed

    replay = page.locator("section.replay").first
    assert replay.get_attribute("data-frame") == "0"
    first_src = replay.locator("img.frame").get_attribute("src")
    replay.locator("button.play").click()
    page.wait_for_function(
        "() => Number(document.querySelector('section.replay').dataset.frame) >= 5",
        timeout=10_000,
    )
    assert replay.locator("img.frame").get_attribute("src") != first_src
    cursor = replay.locator("line.cursor").first.get_attribute("x1")
    assert float(cursor) > 56  # moved right of the plot's left edge with the frames
    assert errors == [] and remote == []


def _mm(error_m) -> str:
    return "–" if error_m is None else f"{round(error_m * 1e3, 6):.1f}"


def test_the_report_refers_to_no_network_address(campaign):
    _, page_dir = campaign
    html = (page_dir / "index.html").read_text()
    assert not re.search(r"https?:|ftp:|\bsrc=\"//|\bhref=", html)
    frames = re.findall(r'"(assets/[^"]+\.jpg)"', html)
    assert frames and all((page_dir / f).is_file() for f in frames)
    # Misses are replayed first: the first replay is one of the misses.
    doc, _ = campaign
    missed = {t["name"] for t in doc["throws"] if not t["success"]}
    first = re.search(r'<section class="replay"[^>]*>\s*<h3>[^<]*· ([\w-]+):', html)
    assert first and first.group(1) in missed


def test_a_comparison_report_has_one_row_per_controller(tmp_path):
    results = tmp_path / "cmp.json"
    args = ["--controllers", "direct,direct0", "--n", "2", "--seed", "4", "--vision", "ideal"]
    assert main(["compare", *args, "--workers", "1", "--json", str(results)]) == 0
    assert main(["report", str(results), "--out", str(tmp_path / "page"), "--replays", "0"]) == 0
    doc = json.loads(results.read_text())
    html = (tmp_path / "page" / "index.html").read_text()
    shown = re.findall(r'<tr class="group"><td>([\w-]+)</td>.*?data-success="([^"]+)"', html)
    assert {name: float(rate) for name, rate in shown} == {
        name: c["success_rate"] for name, c in doc["controllers"].items()
    }


@pytest.mark.parametrize(
    "content, says",
    [
        ("{not json", "is not JSON"),
        ('{"n": 3}', "is not the --json of catchmap eval or compare"),
        ("[1, 2]", "is not the --json of catchmap eval or compare"),
        ('{"success_rate": 1.0, "throws": [{"name": "a"}]}', "is not the --json"),
        ('{"success_rate": 1.0, "throws": []}', "holds no throws"),
    ],
)
def test_report_refuses_a_wrong_file_in_one_line(tmp_path, capsys, content, says):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    assert main(["report", str(bad), "--out", str(tmp_path / "page")]) == 1
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err
    assert not (tmp_path / "page").exists()  # nothing half-written


def test_report_will_not_replace_a_folder_it_did_not_write(campaign, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    source = campaign[1].parent / "late.json"
    assert main(["report", str(source), "--out", str(mine), "--replays", "0"]) == 1
    assert "which catchmap did not write" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "keep"


def test_misses_are_replayed_first_and_a_third_are_catches():
    from catchmap.outputs.report import Group, Results, chosen_throws

    records = [{"name": f"t{k}", "success": k < 3, "reason": "" if k < 3 else "missed"}
               for k in range(10)]  # fmt: skip
    results = Results("eval", [Group("direct", "direct", None, {}, records)], {}, "x")
    names = [r["name"] for _, r in chosen_throws(results, 6)]
    assert names == ["t3", "t4", "t5", "t6", "t0", "t1"]
    assert [r["name"] for _, r in chosen_throws(results, 2)] == ["t3", "t4"]
    caught_only = Results("eval", [Group("d", "d", None, {}, records[:3])], {}, "x")
    assert [r["name"] for _, r in chosen_throws(caught_only, 2)] == ["t0", "t1"]


def test_the_catch_points_lie_on_the_surface_of_the_runs_mapping(tmp_path):
    """The catching surface is the mapping's (its q_α), not the one the families were aimed
    at: with a mapping file whose elbow catches at another angle the points move to that
    sphere about the shoulder."""
    import numpy as np

    from catchmap.arm.robot import Robot
    from catchmap.ball.scenarios import catch_surface_point, generate_throws
    from catchmap.mapping.learned import default_mapping_path
    from catchmap.outputs.report import catch_points, results_of

    doc = json.loads(default_mapping_path("highspeed").read_text(encoding="utf-8"))
    doc["spec"]["q_alpha"] = 1.3
    path = tmp_path / "mapping.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    throws = generate_throws(3, seed=2)
    records = [{"name": t.name, "success": True, "reason": ""} for t in throws]
    robot = Robot()
    shoulder = robot.shoulder_position()
    radii = {}
    for mapping, q_alpha in ((None, np.pi / 2), (str(path), 1.3)):
        campaign = {"throws": records, "success_rate": 1.0, "n": 3}
        campaign |= {"scenario": "paper", "seed": 2, "mapping": mapping}
        results = results_of(campaign, "campaign.json")
        points = catch_points(results, results.groups[0])
        assert len(points) == 3
        surface = catch_surface_point(robot, np.zeros(1), np.zeros(1), q_alpha)[0]
        radius = float(np.linalg.norm(surface - shoulder))
        for point, _ in points:  # the first sample inside, within a sample's travel
            assert radius - 0.02 < np.linalg.norm(point - shoulder) <= radius
        radii[q_alpha] = radius
    assert abs(radii[1.3] - radii[np.pi / 2]) > 0.02
