"""`catchmap report`: the HTML report opened from disk in a real browser (Debian's Chromium,
driven by Playwright): no console error, nothing fetched from a network, the JSON's
numbers on the page, the table filtered, the replay advancing when played. A hostile or
hand-edited results file (issue 27: W1, C11, C3/C4) is refused in one line naming the
field, or gives a page on which no value of it runs script (tests/test_fuzz_report.py
searches further)."""

import functools
import json
import re
import shutil
from pathlib import Path

import pytest

from catchmap.__main__ import main
from hostile import changed, kept_on_disk, one_line_refusal, run_in_process, snapshot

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
    errors = []
    browser_page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    browser_page.on("pageerror", lambda e: errors.append(str(e)))
    remote = kept_on_disk(browser_page)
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
        ("{not json", "not readable JSON"),
        ('{"n": 3}', "is not the --json of catchmap eval or compare"),
        ("[1, 2]", "is not the --json of catchmap eval or compare"),
        ('{"success_rate": 1.0, "throws": [{"name": "a"}]}', """throws[0] has no "success\""""),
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


HOSTILE_NAME = "</script><script>window.__pwned=1</script>"
HOSTILE_LABEL = '"><img src=x onerror="window.__pwned=2;alert(2)">'


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """A comparison, a --families card and a --sweep distance study, one throw a point."""
    folder = tmp_path_factory.mktemp("studies")
    base = ["compare", "--controllers", "direct,direct0", "--vision", "ideal", "--workers", "1"]
    runs = {
        "compare": ["--n", "2", "--seed", "4"],
        "family": ["--n", "1", "--families", "paper,late"],
        "distance": ["--n", "1", "--sweep", "distance=1,2"],
    }
    docs = {}
    for kind, args in runs.items():
        path = folder / f"{kind}.json"
        assert main([*base, *args, "--json", str(path)]) == 0
        docs[kind] = json.loads(path.read_text())
    return docs


def _doc(kind, campaign, studies) -> dict:
    return json.loads(json.dumps(campaign[0] if kind == "eval" else studies[kind]))


def _set(doc, path, value):
    *parents, last = path
    for key in parents:
        doc = doc[key]
    if value is _DELETE:
        del doc[last]
    else:
        doc[last] = value


_DELETE = object()
T0 = ("throws", 0)

# Each hand edit of issue 27 (C3/C4, W1): the document, the field set to a value (or a
# text substitution of the written JSON), and what the one-line refusal names.
HAND_EDITS = {
    "a 5,000-digit integer": ("eval", ("seed",), "9" * 5000, "an integer of 5000 digits"),
    "100,000-deep nesting": ("eval", ("throws",), "[" * 100_000 + "]" * 100_000, "nested deeper"),
    "NaN name": ("eval", (*T0, "name"), "NaN", "NaN is not a JSON number"),
    "a number beyond a float": ("eval", (*T0, "cost"), "1e999", "beyond a float"),
    "a lone surrogate in a name": ("eval", (*T0, "name"), '"\\ud800"', "lone surrogate"),
    "catchable.n a script": (
        "eval",
        ("catchable", "n"),
        "<script>alert(1)</script>",
        "catchable.n must be an integer",
    ),
    "catchable.caught an img": (
        "eval",
        ("catchable", "caught"),
        "<img src=x onerror=alert(1)>",
        "catchable.caught",
    ),
    "more caught than catchable": ("eval", ("catchable", "caught"), 99, "catchable.caught"),
    "success_rate a string": ("eval", ("success_rate",), "1.0", "success_rate must be a finite"),
    "success_rate above 1": ("eval", ("success_rate",), 2.0, "success_rate must be a finite"),
    "a record's number a string": ("eval", (*T0, "pos_error_m"), "0.1", "throws[0].pos_error_m"),
    "miss_reasons a list": ("eval", ("miss_reasons",), ["missed"], "miss_reasons must be an obj"),
    "a miss count a string": ("eval", ("miss_reasons",), {"x": "3"}, 'miss_reasons["x"]'),
    "a throw as a list": ("eval", T0, [1, 2], "throws[0] must be an object"),
    "throws an object": ("eval", ("throws",), {"a": 1}, "throws must be a list"),
    "name: [1]": ("eval", (*T0, "name"), [1], "throws[0].name must be a non-empty string"),
    "success a string": ("eval", (*T0, "success"), "yes", "throws[0].success must be true"),
    "reason null": ("eval", (*T0, "reason"), None, "throws[0].reason must be a string"),
    "no reason": ("eval", (*T0, "reason"), _DELETE, 'throws[0] has no "reason"'),
    "peaks a string": ("eval", (*T0, "peak_tau_ratio"), "high", "throws[0].peak_tau_ratio"),
    "peaks of another arm": ("eval", (*T0, "peak_qd_ratio"), [0.1], "peaks for [1, 4] joints"),
    "an interval of one end": ("eval", ("success_ci95",), [0.1], "success_ci95 must hold 2"),
    "a median a string": ("eval", ("pos_error_m", "median"), "x", "pos_error_m.median"),
    "unknown scenario": ("eval", ("scenario",), "nope", "scenario must be one of"),
    "unknown profile": ("eval", ("profile",), "nope", "profile must be one of"),
    "vision a number": ("eval", ("vision",), 3, "vision must be one of"),
    "a negative seed": ("eval", ("seed",), -1, "seed must be an integer"),
    "a fractional seed": ("eval", ("seed",), 1.5, "seed must be an integer"),
    "a seed as text": ("eval", ("seed",), "2", "seed must be an integer"),
    "a seed true": ("eval", ("seed",), True, "seed must be an integer"),
    "mapping: 5": ("eval", ("mapping",), 5, "mapping must be a non-empty string"),
    "a NUL in throws_path": ("eval", ("throws_path",), "a\0b", "throws_path holds a NUL"),
    "unknown vision_config key": ("eval", ("vision_config",), {"bogus": 1}, '["bogus"] is not'),
    "a camera of 4 px": ("eval", ("vision_config",), {"width": 4}, "vision_config.width"),
    "a camera it refuses": ("eval", ("vision_config",), {"threshold": 0.0}, "not a camera setup"),
    "controller a list": ("eval", ("controller",), [1], "controller must be a non-empty string"),
    "controllers a list": ("compare", ("controllers",), ["direct"], "controllers must be an ob"),
    "a controller's summary gone": (
        "compare",
        ("controllers", "direct", "success_rate"),
        _DELETE,
        'has no "success_rate"',
    ),
    "a throw without a controller": ("compare", (*T0, "direct0"), _DELETE, 'has no "direct0"'),
    "unknown axis": ("family", ("axis",), "nope", "axis must be one of"),
    "unknown family": ("family", ("points", 0, "value"), "nope", "points[0].value must be one"),
    "a family twice": ("family", ("points", 1, "value"), "paper", "points[1].value must be anot"),
    "a point's camera unknown": (
        "family",
        ("points", 0, "vision_config"),
        {"fps": 3},
        'vision_config["fps"] is not',
    ),
    "a swept value off its axis": ("distance", ("points", 0, "value"), 99, "points[0].value"),
    "points an object": ("distance", ("points",), {}, "points must be a list"),
}
RAW = {"a 5,000-digit integer", "100,000-deep nesting", "NaN name", "a number beyond a float",
       "a lone surrogate in a name"}  # fmt: skip


@pytest.mark.parametrize("case", list(HAND_EDITS))
def test_a_hand_edited_results_file_is_refused_in_one_line(
    case, campaign, studies, tmp_path, capsys
):
    kind, field, value, says = HAND_EDITS[case]
    doc = _doc(kind, campaign, studies)
    bad = tmp_path / "bad.json"
    if case in RAW:  # not a JSON value json.dumps writes: put it in the text
        _set(doc, field, "@@")
        bad.write_text(json.dumps(doc).replace('"@@"', value))
    else:
        _set(doc, field, value)
        bad.write_text(json.dumps(doc))
    before = snapshot(tmp_path)
    status, _, err = run_in_process(["report", str(bad), "--out", str(tmp_path / "page")], capsys)
    line = one_line_refusal(err, "report")
    assert status == 1
    assert line.startswith(f"catchmap report: error: {bad}: ") and says in line, line
    assert line.endswith("; give the --json that catchmap eval or compare wrote"), line
    assert changed(before, snapshot(tmp_path)) == []


def test_the_document_in_memory_is_checked_as_the_file_is(campaign):
    """`results_of` (eval/compare --report) and `load_results` share one validator."""
    from catchmap.errors import CatchmapError
    from catchmap.outputs.report import results_of

    doc = _doc("eval", campaign, None)
    doc["catchable"]["n"] = "<script>alert(1)</script>"
    with pytest.raises(CatchmapError, match=r"^eval: catchable\.n must be an integer"):
        results_of(doc, "eval")


def _unreadable(tmp_path):
    import os

    if os.geteuid() == 0:
        pytest.skip("root reads a file of mode 000")
    path = tmp_path / "locked.json"
    path.write_text("{}")
    path.chmod(0)
    return path


def _fifo(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.json")
    return tmp_path / "fifo.json"


@pytest.mark.parametrize(
    "make, says",
    [
        (lambda d: d / "missing.json", "no such file"),
        (lambda d: d, "is a folder"),
        (lambda d: (d / "a_file").write_text("{}") and d / "a_file" / "x.json", "cannot be read"),
        (_fifo, "is not a regular file"),
        (_unreadable, "cannot be read"),
    ],
    ids=["missing", "a folder", "under a file", "a FIFO", "unreadable"],
)
def test_report_refuses_a_path_it_cannot_read_in_one_line(tmp_path, capsys, make, says):
    path = make(tmp_path)
    out = tmp_path.parent / f"{tmp_path.name}-page"
    status, _, err = run_in_process(["report", str(path), "--out", str(out)], capsys)
    line = one_line_refusal(err, "report")
    assert status == 1 and line.startswith(f"catchmap report: error: {path}: ") and says in line
    assert not out.exists()


def _hostile_doc(campaign) -> dict:
    """The campaign, its throws renamed and relabelled to run script if not escaped."""
    doc = _doc("eval", campaign, None)
    missed = next(k for k, t in enumerate(doc["throws"]) if not t["success"])
    doc["throws"][missed]["reason"] = "<img src=x onerror=alert(1)>"
    doc["miss_reasons"] = {"<img src=x onerror=alert(1)>": 1}
    doc["controller"] = HOSTILE_LABEL
    doc["throws"][1 if missed != 1 else 2]["name"] = "<!--<script>"
    doc["throws"][3 if missed != 3 else 4]["name"] = HOSTILE_NAME
    doc["throws"].append({**doc["throws"][missed], "name": "'\"&amp;<b>"})
    return doc


def test_hostile_names_and_labels_are_escaped_on_the_page(campaign, tmp_path, capsys):
    results = tmp_path / "hostile.json"
    results.write_text(json.dumps(_hostile_doc(campaign)))
    out = tmp_path / "page"
    status, _, err = run_in_process(["report", str(results), "--out", str(out)], capsys)
    assert status == 0, err
    html = (out / "index.html").read_text()
    block = re.search(r'<script id="report-data" type="application/json">(.*?)</script>', html)
    assert not re.search("[<>&]", block.group(1))  # nothing can end or confuse the element
    names = {row["name"] for row in json.loads(block.group(1))["throws"]}
    assert {"<!--<script>", HOSTILE_NAME, "'\"&amp;<b>"} <= names
    for raw in ("<!--", "<script>window", "<img src=x", "<b>", '"><img'):
        assert raw not in html
    assert html.count("<script") == 2  # the data block and the page's own


def _flown_again_doc(campaign, tmp_path, what) -> dict:
    doc = _doc("eval", campaign, None)
    if what == "mapping":
        doc["mapping"] = str(tmp_path / "moved" / "mapping.json")
    elif what == "throws":
        (tmp_path / "throw.csv").write_text("not,a\nthrow,file\n")
        doc |= {"throws_path": str(tmp_path / "throw.csv"), "seed": None, "scenario": None}
    else:
        doc["controller"] = "someone-elses"
    return doc


@pytest.mark.parametrize("what", ["mapping", "throws", "controller"])
def test_a_report_of_throws_that_cannot_be_flown_again_is_a_page(what, campaign, tmp_path, capsys):
    """A moved mapping, an unreadable throw file, a controller not registered here: the
    JSON's own numbers still make a page, without the replays, saying why."""
    results = tmp_path / "results.json"
    results.write_text(json.dumps(_flown_again_doc(campaign, tmp_path, what)))
    out = tmp_path / "page"
    argv = ["report", str(results), "--out", str(out), "--replays", "1"]
    status, _, err = run_in_process(argv, capsys)
    assert status == 0, err
    html = (out / "index.html").read_text()
    assert 'class="replay"' not in html and "No throw to replay" in html
    if what != "controller":
        assert "The throws cannot be flown again: " in html
        assert ("moved" if what == "mapping" else "throw.csv") in html


def _page_of(results, out: Path) -> Path:
    from catchmap.outputs.report import write_report

    return write_report(results, out, replays=0)


def _unchecked_catchable(tmp_path) -> Path:
    """A page made from Results the validator never saw: catchable n and caught scripts."""
    from catchmap.outputs.report import Group, Results

    records = [{"name": "t0", "success": True, "reason": ""}]
    summary = {"success_rate": 1.0, "catchable": {
        "n": "<img src=x onerror=alert(1)>", "caught": "<script>alert(2)</script>",
        "success_rate": None,
    }}  # fmt: skip
    group = Group("direct", "direct", None, summary, records)
    return _page_of(Results("eval", [group], {}, "unchecked"), tmp_path / "unchecked")


def _dismissed(dialogs: list, dialog) -> None:
    dialogs.append(dialog.message)
    dialog.dismiss()


@needs_chromium
def test_no_hostile_results_file_runs_script_in_the_browser(campaign, browser, tmp_path):
    """W1 and C11 in Chromium: no dialog, no injected script, and the page's own script
    ran (the throw table has its rows)."""
    pages = {"unchecked catchable": (_unchecked_catchable(tmp_path), 1)}
    doc = _hostile_doc(campaign)
    for name, edit in (
        ("hostile", doc),
        ("only <!--<script>", {**_doc("eval", campaign, None)}),
    ):
        if name.startswith("only"):
            edit["throws"][0]["name"] = "<!--<script>"
        path = tmp_path / f"{len(pages)}.json"
        path.write_text(json.dumps(edit))
        out = tmp_path / f"page{len(pages)}"
        assert main(["report", str(path), "--out", str(out), "--replays", "0"]) == 0
        pages[name] = (out / "index.html", len(edit["throws"]))
    for name, (path, rows) in pages.items():
        page, dialogs = browser.new_page(), []
        page.on("dialog", functools.partial(_dismissed, dialogs))
        open_page(page, path)
        page.wait_for_timeout(200)  # an injected img's onerror would have fired by now
        assert dialogs == [], name
        assert page.evaluate("() => typeof window.__pwned") == "undefined", name
        assert page.locator("#throws").get_attribute("data-rows") == str(rows), name
        assert page.locator("#throws tbody tr").count() == rows, name
        page.close()


def test_the_camera_settings_of_a_stereo_study_are_read_back():
    """Issue 29: a file holding the lens's settings (the published distortion curve) is
    read with them; one from before the camera knobs, as made without them."""
    from catchmap.outputs.results_file import _Check, load_results
    from catchmap.perception.stereo import VisionConfig

    load_results(Path(__file__).parents[1] / "docs/results/sensing/distortion.json")
    now = _Check("x").vision_config(vars(VisionConfig()), "vision_config")
    assert (now["lens_k1"], now["distortion_error"]) == (-0.1, 0.02)
    old = {k: v for k, v in vars(VisionConfig()).items() if k not in ("lens_k1", "lens_k2")}
    for key in ("calibration_deg", "distortion_error", "frame_jitter_s"):
        del old[key]
    before = _Check("x").vision_config(old, "vision_config")
    assert before["lens_k1"] == before["calibration_deg"] == before["frame_jitter_s"] == 0.0
