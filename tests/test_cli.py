"""The command line, called as `main(argv)`: real work, one-line errors, exit codes."""

import json

import matplotlib.image as mpimg
import mujoco
import numpy as np
import pytest

from catchmap.__main__ import main
from catchmap.ball.throw_file import read_throws


def test_demo_catches_and_writes_plots_frames_and_record(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "CAUGHT" in out and "MuJoCo warnings: none" in out
    for name in ("joints.png", "frames.png"):
        image = mpimg.imread(tmp_path / name)
        # A real picture, not a blank frame: many distinct colours.
        assert len(np.unique(image.reshape(-1, image.shape[-1])[:, :3], axis=0)) > 100
    frames = mpimg.imread(tmp_path / "frames.png")
    assert frames.shape[0] >= 4 * 240 and frames.shape[1] >= 6 * 320
    (throw,) = read_throws(tmp_path / "throw.csv")
    assert throw.p_aim is not None and len(throw.t_s) > 100
    record = json.loads((tmp_path / "record.json").read_text())
    assert record["success"] is True
    assert not list(tmp_path.glob(".*tmp")), "no temporary file left behind"


def test_throws_and_scene_commands(tmp_path):
    assert main(["throws", "--n", "3", "--seed", "5", "--out", str(tmp_path / "t")]) == 0
    assert [t.name for t in read_throws(tmp_path / "t")] == [f"seed5-{k:04d}" for k in range(3)]
    xml = tmp_path / "scene.xml"
    assert main(["scene", "--profile", "stock", "--out", str(xml)]) == 0
    model = mujoco.MjModel.from_xml_path(str(xml))
    assert model.actuator_ctrlrange[0, 1] == pytest.approx(62.6)


def test_user_errors_are_one_line_and_exit_non_zero(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["demo", "--out", str(blocker / "sub")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("catchmap demo: error: --out ") and "is a file, not a folder" in err
    assert "\n" not in err
    assert main(["throws", "--n", "0", "--out", str(tmp_path / "t")]) == 1
    assert "--n must be in [1," in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--profile", "turbo"])
    assert exc.value.code != 0


@pytest.mark.parametrize(
    "argv, says",
    [
        (["eval", "--seed", "-1"], "--seed"),
        (["throws", "--seed", "-1", "--out", "x"], "--seed"),
        (["eval", "--workers", "-3"], "--workers"),
        (["eval", "--vision", "stereo", "--pixel-noise", "nan"], "--pixel-noise"),
        (["eval", "--vision", "stereo", "--latency", "1e9"], "--latency"),
        (["eval", "--vision", "stereo", "--fps", "10"], "--fps"),
        (["eval", "--vision", "ideal", "--pixel-noise", "0.1"], "--vision ideal"),
        (["eval", "--vision", "ideal", "--distractor"], "--vision ideal"),
        (["eval", "--lens-k1", "0.9"], "--lens-k1"),
        (["eval", "--distortion-error", "-0.1"], "--distortion-error"),
        (["eval", "--vision", "ideal", "--lens-k2", "0.01"], "--vision ideal"),
        (["eval", "--json", "/nonexistent-folder/e.json"], "--json"),
    ],
)
def test_flags_out_of_range_or_meaningless_are_refused_in_one_line(argv, says, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err and "Traceback" not in err


def test_n_with_throws_is_refused(tmp_path, capsys):
    from catchmap.ball.scenarios import generate_throws
    from catchmap.ball.throw_file import write_throw

    write_throw(tmp_path / "a.csv", generate_throws(1, seed=0)[0])
    assert main(["eval", "--throws", str(tmp_path), "--n", "5"]) == 1
    assert "--n" in capsys.readouterr().err


def test_eval_generates_the_thrower_family_when_none_is_named(tmp_path, capsys):
    """Issue 29: `eval`'s default throws are aimed at no controller's surface; `compare`
    keeps the paper's."""
    from catchmap.ball.scenarios import generate_throws

    out = tmp_path / "e.json"
    argv = ["eval", "--n", "2", "--seed", "5", "--vision", "ideal", "--workers", "1"]
    assert main([*argv, "--json", str(out)]) == 0
    assert "thrower family, seed 5" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["scenario"] == "thrower"
    names = [t.name for t in generate_throws(2, seed=5, scenario="thrower")]
    assert [r["name"] for r in doc["throws"]] == names
    assert names != [t.name for t in generate_throws(2, seed=5, scenario="paper")]
