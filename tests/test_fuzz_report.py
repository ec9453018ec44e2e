"""Fuzzing `catchmap report` (issue 27): a real campaign's results JSON, an ``eval``'s and a
``compare``'s, mutated field by field (a field replaced by any JSON value, deleted, or given
a hostile text: ``</script>``, ``<!--<script>``, an ``onerror`` image, quotes), its text
cut or spliced, and documents made up of its keys. Whatever the input, ``report`` either
refuses it in one line with a non-zero exit and writes nothing, or writes a page in which
no value of the file can end or confuse a script element or make a tag; it never prints a
traceback, and nothing but ``--out`` changes. Every page written is opened from disk in
Debian's Chromium (driven by Playwright, as in tests/test_report.py): no dialog opens, no
injected script sets ``window.__pwned``, the page's own script runs to its end without an
error and fills the throw table with one row per throw of its data. Without Chromium the
pages are checked as text only.

The example counts come from the profile (tests/conftest.py): ``--hypothesis-profile=long``
for a long search.
"""

import json
import re
import shutil
import uuid
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from catchmap.__main__ import main
from hostile import changed, kept_on_disk, one_line_refusal, run_in_process, snapshot

HOSTILE = (
    "</script>",
    "<!--<script>",
    "</script><script>window.__pwned=1</script>",
    "<img src=x onerror=alert(1)>",
    "<script>window.__pwned=1</script>",
    '<img src=x onerror="window.__pwned=1">',
    "<svg onload=window.__pwned=1>",
    "\"'><script>alert(1)</script>",
    '"><img src=x onerror=alert(1)>',
    "'",
    '"',
    "&amp;",
    "<!--",
    "-->",
    "\u2028",
    "\ud800",
    "\x00",
    "a\nb",
    "",
    "direct",
    "paper",
    "late",
    "stereo",
    "..",
)
# What a page must never hold raw: the starts of injected markup.
INJECTED = ("<!--", "<script>window", "<img")
DATA_BLOCK = re.compile(r'<script id="report-data" type="application/json">(.*?)</script>', re.S)

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"

# capsys, function-scoped, serves every example: run_in_process reads and clears it
_FUZZ = settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

# short texts, hostile ones, and one a character over the validator's bound (made by map,
# so that a failure's report stays short)
texts = st.text(max_size=12) | st.sampled_from(HOSTILE) | st.just(1001).map(lambda n: "x" * n)
scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.sampled_from([float("nan"), float("inf"), 0.5, 1, 0, -1, 2**63])
    | texts
)
# texts a page shows as they are: markup, quotes, any short non-empty text
markup = st.sampled_from([h for h in HOSTILE if h and h != "\ud800"]) | st.text(min_size=1)
json_values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(texts, inner, max_size=4),
    max_leaves=8,
)


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A folder holding the real results of an ``eval`` and a ``compare`` (two throws)."""
    folder = tmp_path_factory.mktemp("fuzz-report")
    base = ["--n", "2", "--vision", "ideal", "--workers", "1"]
    assert main(["eval", *base, "--json", str(folder / "eval.json")]) == 0
    controllers = ["--controllers", "direct,direct0"]
    assert main(["compare", *controllers, *base, "--json", str(folder / "compare.json")]) == 0
    (folder / "keep.txt").write_text("a file no report names")
    return folder


@pytest.fixture(scope="module")
def browser():
    """Debian's Chromium, launched once for the module (as tests/test_report.py launches
    it), as one browser context in which each page is opened in a fresh tab; None where
    Chromium is not installed, and the pages are then checked as text only."""
    if not Path(CHROMIUM).exists():
        yield None
        return
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        launched = p.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
        )
        context = launched.new_context()
        yield context
        context.close()
        launched.close()


def _opened(browser, page_file: Path, data: dict) -> None:
    """``page_file`` opened from disk in a fresh tab: no dialog, no injected script
    (``window.__pwned`` unset), no error from the page's script, which ran to its end and
    put one row in the throw table for each throw of the page's data."""
    page = browser.new_page()
    try:
        dialogs, errors = [], []

        def dialog(d):
            dialogs.append(f"{d.type}: {d.message}")
            d.dismiss()

        page.on("dialog", dialog)
        page.on("pageerror", lambda e: errors.append(str(e)))
        remote = kept_on_disk(page)
        page.goto(page_file.as_uri())  # waits for load: the page's script is inline
        seen = page.evaluate(
            """() => ({
                pwned: typeof window.__pwned,
                ready: document.body ? document.body.dataset.ready || null : null,
                rows: (document.getElementById("throws") || {dataset: {}}).dataset.rows || null,
                trs: document.querySelectorAll("#throws tbody tr").length,
                scripts: document.scripts.length,
            })"""
        )
        assert dialogs == [] and errors == [] and remote == [], (dialogs, errors, remote)
        assert seen["pwned"] == "undefined", seen
        assert seen["scripts"] == 2, seen  # nothing the file held became a script element
        n = len(data["throws"])
        assert seen == {**seen, "ready": "1", "rows": str(n), "trs": n}, (seen, n)
    finally:
        page.close()


def _paths(value, prefix=()):
    """Every field of a JSON document, as the keys and indexes leading to it."""
    found = [prefix] if prefix else []
    if isinstance(value, dict):
        for key, v in value.items():
            found += _paths(v, (*prefix, key))
    elif isinstance(value, list):
        for k, v in enumerate(value):
            found += _paths(v, (*prefix, k))
    return found


def _report(work, text: str, capsys, browser) -> None:
    """``report`` of ``text`` as a results file: a page, or a refusal in one line; no
    traceback, nothing changed but --out, no injectable text on a page, and in Chromium
    (where installed) a page that runs its own script and no injected one."""
    results = work / "results.json"
    results.write_text(text, encoding="utf-8", errors="surrogatepass")
    out = work / f"page-{uuid.uuid4().hex}"
    before = snapshot(work)
    try:
        argv = ["report", str(results), "--out", str(out), "--replays", "0"]
        status, _, err = run_in_process(argv, capsys)
        event("a page" if status == 0 else "refused")
        if status == 0:
            html = (out / "index.html").read_text(encoding="utf-8")
            block = DATA_BLOCK.findall(html)
            assert len(block) == 1 and not re.search("[<>&]", block[0])
            assert not [raw for raw in INJECTED if raw in html]
            assert html.count("<script") == 2  # the data block and the page's own
            if browser is not None:
                _opened(browser, out / "index.html", json.loads(block[0]))
        else:
            one_line_refusal(err, "report")
            assert status == 1 and not out.exists()
        assert changed(before, snapshot(work), outputs=(out.name,)) == []
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _mutated(doc, data) -> dict:
    doc = json.loads(json.dumps(doc))
    for _ in range(data.draw(st.integers(1, 3), label="edits")):
        paths = _paths(doc)
        if not paths:
            break
        *parents, last = data.draw(st.sampled_from(paths), label="field")
        holder = doc
        for key in parents:
            holder = holder[key]
        edit = data.draw(st.sampled_from(["value", "hostile", "delete"]), label="edit")
        if edit == "delete":
            del holder[last]
        else:
            holder[last] = data.draw(
                json_values if edit == "value" else st.sampled_from(HOSTILE), label="to"
            )
    return doc


@_FUZZ
@given(kind=st.sampled_from(["eval", "compare"]), data=st.data())
def test_a_results_file_with_any_field_changed_is_reported_or_refused(
    work, capsys, browser, kind, data
):
    doc = json.loads((work / f"{kind}.json").read_text())
    _report(work, json.dumps(_mutated(doc, data)), capsys, browser)


@_FUZZ
@given(kind=st.sampled_from(["eval", "compare"]), data=st.data())
def test_hostile_text_in_the_names_and_reasons_never_reaches_the_page_raw(
    work, capsys, browser, kind, data
):
    """Names, reasons, kinds and the controller are texts a page shows: markup or any
    other text there gives a page with nothing injectable in it."""
    doc = json.loads((work / f"{kind}.json").read_text())
    records = doc["throws"] if kind == "eval" else [t["direct"] for t in doc["throws"]]
    for record in records:
        for key in ("name", "reason", "catch_kind", "catchable_why"):
            if data.draw(st.booleans(), label=key):
                record[key] = data.draw(markup, label=key)
    if kind == "eval":
        doc["controller"] = data.draw(markup, label="controller")
        doc["miss_reasons"] = {data.draw(markup, label="reason"): 1}
    else:
        name = data.draw(markup, label="controller")
        summaries = doc["controllers"].items()
        doc["controllers"] = {name if k == "direct" else k: v for k, v in summaries}
        for throw in doc["throws"]:
            throw[name] = throw.pop("direct")
    _report(work, json.dumps(doc), capsys, browser)


@_FUZZ
@given(kind=st.sampled_from(["eval", "compare"]), data=st.data())
def test_a_results_file_cut_or_spliced_is_refused_in_one_line(work, capsys, browser, kind, data):
    text = (work / f"{kind}.json").read_text()
    at = data.draw(st.integers(0, len(text)), label="at")
    edit = data.draw(st.sampled_from(["cut", "insert", "replace"]), label="edit")
    piece = data.draw(
        st.text(max_size=8) | st.sampled_from(["[" * 5000, "9" * 400, "NaN", "\\ud800", '"'])
    )
    if edit == "cut":
        text = text[:at]
    elif edit == "insert":
        text = text[:at] + piece + text[at:]
    else:
        text = text[:at] + piece + text[at + len(piece) :]
    _report(work, text, capsys, browser)


KEYS = ("throws", "controllers", "points", "axis", "success_rate", "catchable", "seed",
        "scenario", "profile", "vision", "vision_config", "mapping", "throws_path", "value",
        "name", "success", "reason", "miss_reasons", "controller")  # fmt: skip


@_FUZZ
@given(
    doc=json_values
    | st.dictionaries(st.sampled_from(KEYS), json_values, max_size=8)
    | st.fixed_dictionaries(
        {
            "success_rate": st.just(0.5),
            "throws": st.lists(
                st.dictionaries(st.sampled_from(KEYS), json_values, max_size=5), max_size=3
            ),
        }
    )
)
def test_a_document_made_up_of_its_keys_is_refused_in_one_line(work, capsys, browser, doc):
    _report(work, json.dumps(doc), capsys, browser)
