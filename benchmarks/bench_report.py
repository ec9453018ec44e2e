"""How fast a report opens in headless Chromium, against an empty page opened the same way
in the same run.

Opens ``REPORT/index.html`` from disk (a fresh tab each time) and takes the page's own
clock at the moment its script has built everything (``body[data-ready]``:
``performance.now()``, from the start of navigation); the reference is an empty HTML file
beside it, read the same way. Prints the median of each over the runs and their ratio.

Run: python benchmarks/bench_report.py REPORT_DIR [--runs N]
(e.g. after ``catchmap eval --n 200 --json r.json --report REPORT_DIR``)
"""

import argparse
import json
import shutil
import statistics
import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

READY = "() => document.body && document.body.dataset.ready === '1'"


def opened_ms(browser, path: Path, wait_ready: bool) -> float:
    page = browser.new_page()
    page.goto(path.as_uri())
    if wait_ready:
        page.wait_for_function(READY, timeout=30_000)
        ms = page.evaluate("() => performance.now()")
    else:
        page.wait_for_load_state("load")
        ms = page.evaluate("() => performance.now()")
    page.close()
    return float(ms)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("report", type=Path, help="a report's folder (holding index.html)")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    page = args.report / "index.html"
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        empty = Path(tmp) / "empty.html"
        empty.write_text("<!DOCTYPE html><html><body></body></html>")
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        report = [opened_ms(browser, page, True) for _ in range(args.runs)]
        blank = [opened_ms(browser, empty, False) for _ in range(args.runs)]
        browser.close()
    data = json.loads(
        page.read_text().split('type="application/json">', 1)[1].split("</script>", 1)[0]
    )
    rows = len(data["throws"])
    size = sum(f.stat().st_size for f in args.report.rglob("*") if f.is_file()) / 1e6
    r, b = statistics.median(report), statistics.median(blank)
    print(f"report: {rows} throw rows, {size:.1f} MB with its frames")
    print(f"opened and built in {r:.0f} ms (median of {args.runs}); an empty page {b:.0f} ms")
    print(f"ratio report / empty page: {r / b:.1f}")


if __name__ == "__main__":
    main()
