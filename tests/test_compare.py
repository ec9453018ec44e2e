"""`catchmap compare`: identical throws through several controllers, paired statistics, the
same records as `eval` gives, and refusals in one line."""

import json
from dataclasses import replace

import pytest

from catchmap.__main__ import main
from catchmap.evaluation.compare import Comparison, mcnemar_exact
from catchmap.evaluation.record import ThrowRecord
from catchmap.evaluation.stats import summarize


def test_the_exact_mcnemar_test():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(0, 6) == pytest.approx(2 / 64)  # both tails of 6 heads in 6
    assert mcnemar_exact(1, 9) == pytest.approx(2 * 11 / 1024)
    assert mcnemar_exact(9, 1) == mcnemar_exact(1, 9)


def test_paired_counts_are_throw_by_throw():
    base = ThrowRecord.failed("t", 4, "missed")
    a = [replace(base, name=f"t{k}", success=k < 6) for k in range(10)]  # 0-5 caught
    b = [replace(base, name=f"t{k}", success=k >= 4) for k in range(10)]  # 4-9 caught
    comparison = Comparison({"a": a, "b": b}, {"a": summarize(a, 1.0), "b": summarize(b, 1.0)})
    pair = comparison.paired()["a vs b"]
    assert (pair["only_a"], pair["only_b"], pair["both"], pair["neither"]) == (4, 4, 2, 0)
    assert pair["mcnemar_p"] == 1.0
    assert "only a:    4" in comparison.table()


def test_direct_gives_the_same_records_through_compare_as_through_eval(tmp_path, capsys):
    args = ["--scenario", "paper", "--n", "3", "--seed", "9", "--vision", "ideal", "--workers", "1"]
    out = tmp_path / "cmp"
    assert (
        main(
            [
                "compare",
                "--controllers",
                "direct,direct0",
                *args,
                "--out",
                str(out),
                "--json",
                str(tmp_path / "c.json"),
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "c.json").read_text())
    assert set(doc["controllers"]) == {"direct", "direct0"} and "direct vs direct0" in doc["paired"]
    assert (out / "success.png").stat().st_size > 0 and (out / "table.txt").exists()
    assert (out / "torque.png").stat().st_size > 0
    assert {p.name for p in out.glob("*.jsonl")} == {"direct.jsonl", "direct0.jsonl"}
    for name in ("direct", "direct0"):
        assert main(["eval", "--controller", name, *args, "--json", str(tmp_path / "e.json")]) == 0
        evaluated = json.loads((tmp_path / "e.json").read_text())["throws"]
        compared = [throw[name] for throw in doc["throws"]]
        assert compared == evaluated, name
    # Each controller's summary is eval's too.
    assert (
        doc["controllers"]["direct0"]["success_rate"]
        == json.loads((tmp_path / "e.json").read_text())["success_rate"]
    )


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--controllers", "direct"], "at least two different controllers"),
        (["--controllers", "direct,direct"], "at least two different controllers"),
        (["--controllers", "direct,warp"], "at least two different controllers"),
        (["--resume"], "--resume continues the streams in --out"),
        (["--vision", "ideal", "--fps", "100"], "mean nothing with --vision ideal"),
    ],
)
def test_compare_refuses_in_one_line(argv, says, capsys):
    assert main(["compare", "--n", "2", *argv]) == 1
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err


def test_a_card_and_a_sweep_are_whole_comparisons_per_point(tmp_path):
    """--families: each family's comparison is the one `compare --scenario` gives; the
    card's cells are those comparisons' rates. --sweep distance: the same flights, first
    seen nearer, in one folder per point."""
    args = ["--controllers", "direct,direct0", "--n", "2", "--seed", "5", "--vision", "ideal"]
    args += ["--workers", "1"]
    out = tmp_path / "card"
    assert main(["compare", *args, "--families", "paper,lob", "--out", str(out)]) == 0
    assert main(["compare", *args, "--families", "paper,lob", "--out", str(out), "--resume",
                 "--json", str(tmp_path / "card.json")]) == 0  # fmt: skip
    card = json.loads((tmp_path / "card.json").read_text())
    assert card["axis"] == "family" and [p["value"] for p in card["points"]] == ["paper", "lob"]
    assert main(["compare", *args, "--scenario", "lob", "--json", str(tmp_path / "lob.json")]) == 0
    lob = json.loads((tmp_path / "lob.json").read_text())
    assert card["points"][1]["throws"] == lob["throws"]
    rate = lob["controllers"]["direct0"]["success_rate"]
    assert "| lob | 2 |" in (out / "card.md").read_text()
    assert f"{rate:.1%}" in (out / "card.md").read_text().splitlines()[3]
    assert (out / "families.png").stat().st_size > 0
    assert {p.name for p in (out / "lob").glob("*.jsonl")} == {"direct.jsonl", "direct0.jsonl"}

    sweep = tmp_path / "sweep"
    assert main(["compare", *args, "--sweep", "distance=2.0,1.2", "--out", str(sweep),
                 "--json", str(tmp_path / "sweep.json")]) == 0  # fmt: skip
    points = json.loads((tmp_path / "sweep.json").read_text())["points"]
    assert [p["value"] for p in points] == [2.0, 1.2]
    far, near = (p["throws"][0]["direct"] for p in points)
    assert far["name"] == near["name"]  # the same flight, first seen nearer
    assert (sweep / "sweep-distance.png").stat().st_size > 0
    assert {p.name for p in sweep.iterdir() if p.is_dir()} == {"distance-2", "distance-1.2"}


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--sweep", "fps=1000,250"], "means nothing with --vision ideal"),
        (["--sweep", "speed=1,2"], "--sweep must be AXIS=V1,V2,..."),
        (["--sweep", "distance=2.0"], "at least two different values"),
        (["--sweep", "distance=2.0,9"], "at least two different values in [0.5, 3]"),
        (["--sweep", "distance=a,b"], "values must be numbers"),
        (["--families", "paper,warp"], "--families must name different families"),
        (["--families", "paper", "--scenario", "lob"], "drop --scenario"),
        (["--sweep", "distance=2,1", "--scenario", "lob"], "sweeps the late family"),
    ],
)
def test_a_study_refuses_in_one_line(argv, says, capsys):
    assert main(["compare", "--n", "2", "--vision", "ideal", *argv]) == 1
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err


def test_a_camera_sweep_refuses_its_own_flag(capsys):
    assert main(["compare", "--n", "2", "--sweep", "fps=1000,250", "--fps", "500"]) == 1
    assert "drop --fps" in capsys.readouterr().err


def test_a_study_is_planned_by_the_api_before_it_runs():
    """`catchmap.evaluation.study.plan_study`: what each point sets, by flag name."""
    from catchmap.errors import CatchmapError
    from catchmap.evaluation.study import distance_throws, plan_study

    def plan(families, sweep, **settings):
        points = plan_study(families, sweep, {"vision": "stereo", **settings})
        return None if points is None else [(p.axis, p.value, p.changes) for p in points]

    assert plan(None, None) is None
    assert plan("paper,lob", None) == [
        ("family", "paper", {"scenario": "paper"}),
        ("family", "lob", {"scenario": "lob"}),
    ]
    assert plan(None, "fps=250,1000") == [
        ("fps", 250.0, {"fps": 250.0}),
        ("fps", 1000.0, {"fps": 1000.0}),
    ]
    assert plan(None, "delay=0,0.01")[1] == ("delay", 0.01, {"actuation_delay": 0.01})
    assert plan(None, "distance=2,1", scenario="late")[1] == ("distance", 1.0, {"scenario": "late"})
    for families, sweep, settings, says in (
        ("paper", None, {"throws": "x.csv"}, "drop --throws"),
        ("paper", None, {"scenario": "lob"}, "drop --scenario"),
        (
            None,
            "delay=0,0.01",
            {"exact_joints": True, "actuation_delay": 0.0},
            "drop --exact-joints",
        ),
        (None, "filter=10,100", {"velocity_filter": 50.0}, "drop --velocity-filter"),
        (
            None,
            "fps=250,1000",
            {"vision": "ideal", "fps": 500.0},
            "means nothing with --vision ideal",
        ),
        (None, "fps=250", {}, "at least two different values"),
    ):
        with pytest.raises(CatchmapError, match=says):
            plan(families, sweep, **settings)
    # A distance sweep's throws: the same flights, first seen later at the nearer distance.
    near, far = distance_throws(1.2, 2, seed=3), distance_throws(2.0, 2, seed=3)
    assert [t.name for t in near] == [t.name for t in far]
    assert all(a.t_s[0] > b.t_s[0] for a, b in zip(near, far, strict=True))
