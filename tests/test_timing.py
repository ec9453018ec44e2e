"""The controller's cycle times over a campaign (issue 30): binned exactly, added up
across throws, in the summary and never in a record. No test here asserts a time."""

import json

import numpy as np

from catchmap.__main__ import main
from catchmap.evaluation.timing import EDGES_NS, CycleLog, CycleTimes, CycleTotals


def _totals(*throws) -> CycleTotals:
    totals = CycleTotals()
    for times, first_seen in throws:
        totals.add(CycleTimes.of_throw(CycleLog(list(times), first_seen)))
    return totals


def test_quantiles_are_bin_edges_at_most_four_percent_above_and_the_max_exact():
    rng = np.random.default_rng(0)
    times = rng.lognormal(np.log(20e3), 0.8, 50_000).astype(np.int64)
    totals = _totals((times, 7))
    assert totals.cycles == len(times) and totals.max_ns == times.max()
    assert totals.first_seen_ns == [int(times[7])]
    for q in (0.5, 0.99, 0.999):
        true = np.quantile(times, q, method="inverted_cdf")
        assert true <= totals.quantile_ns(q) <= 1.04 * true
    assert np.all(np.diff(EDGES_NS) / EDGES_NS[:-1] < 0.0401)


def test_throws_add_up_as_one_and_times_off_the_bins_are_kept():
    a, b = [150, 90, 3_000, 2_000_000_000], [40, 41, 42]
    together = _totals((a, 1), (b, None), ([], None))
    whole = _totals((a + b, 1))
    np.testing.assert_array_equal(together.counts, whole.counts)
    assert together.max_ns == 2_000_000_000 and together.first_seen_ns == [90]
    assert together.quantile_ns(1.0) == 2_000_000_000  # beyond the last edge: the max
    assert together.quantile_ns(0.0) == EDGES_NS[0]  # the first bin holding a time
    assert CycleTotals().as_dict() is None
    assert _totals(([5_000], None)).as_dict()["first_seen_max"] is None


def test_eval_json_has_the_cycle_times_of_every_step_and_no_record_has_any(tmp_path):
    out = tmp_path / "e.json"
    argv = ["eval", "--scenario", "paper", "--n", "2", "--vision", "ideal", "--workers", "2"]
    assert main([*argv, "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    c = doc["controller_cycle_us"]
    assert c["cycles"] == doc["sim_steps"] > 1000
    assert 0 < c["median"] <= c["p99"] <= c["p999"] <= c["max"]
    assert c["first_seen_median"] <= c["first_seen_max"] <= c["max"]
    for record in doc["throws"]:
        assert not any("cycle" in key for key in record)
