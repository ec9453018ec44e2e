"""The compiled vision path (perception/vision.c) against the Python modules it replaces:
image formation and blobs bit for bit, triangulation to rounding, a whole stereo throw to
1e-9, and the fallback where there is no compiler. (The filter is the core's alone:
tests/test_estimator.py.)"""

import numpy as np
import pytest

from catchmap.ball.scenarios import generate_throws
from catchmap.evaluation.episode import build_rig, run_throw
from catchmap.perception import native
from catchmap.perception.detector import find_blobs
from catchmap.perception.image import Frame, background
from catchmap.perception.stereo import StereoVision
from catchmap.perception.triangulation import point_covariance, triangulate
from catchmap.sim.simulation import Simulation

pytestmark = pytest.mark.skipif(native.library() is None, reason="no C compiler")


@pytest.fixture
def reference(monkeypatch):
    """A function that runs its argument with the Python modules instead of the C."""

    def run(function, *args):
        monkeypatch.setenv("CATCHMAP_NATIVE_VISION", "0")
        native.library.cache_clear()
        try:
            return function(*args)
        finally:
            monkeypatch.delenv("CATCHMAP_NATIVE_VISION")
            native.library.cache_clear()

    return run


def _random_frames(count: int):
    """(frame kwargs, window) pairs: discs in and out of the image, backgrounds with clutter
    and a distractor, no noise to heavy noise, windows inside, across and outside."""
    rng = np.random.default_rng(0)
    for t in range(count):
        back = None if t % 3 == 0 else background(128, 128, 0.3 * (t % 2), t % 5 == 1, t)
        discs = [
            (rng.uniform(-10, 140), rng.uniform(-10, 140), rng.uniform(0.3, 12))
            for _ in range(int(rng.integers(0, 4)))
        ]
        u0, v0, w = (
            int(rng.integers(-20, 130)),
            int(rng.integers(-20, 130)),
            int(rng.integers(1, 40)),
        )
        window = (0, 0, 128, 128) if t % 7 == 0 else (u0, v0, u0 + w, v0 + w)
        yield dict(discs=discs, background=back, noise=(0.0, 0.05, 0.3)[t % 3], seed=t), window


def _frame(kwargs) -> Frame:
    rng = np.random.default_rng(kwargs["seed"])
    return Frame(128, 128, kwargs["discs"], kwargs["background"], kwargs["noise"], rng, 4)


def test_window_pixels_and_blobs_are_the_python_ones_bit_for_bit(reference):
    for kwargs, window in _random_frames(600):
        origin = (max(window[0], 0), max(window[1], 0))
        fast = _frame(kwargs)
        pixels = fast.pixels(*window)
        slow = reference(lambda k=kwargs, w=window: _frame(k).pixels(*w))
        np.testing.assert_array_equal(pixels, slow)
        blobs = find_blobs(pixels, 0.5, origin)
        expected = reference(find_blobs, pixels, 0.5, origin)
        assert [(list(b.uv), b.area, b.fill) for b in blobs] == [
            (list(b.uv), b.area, b.fill) for b in expected
        ]
        # One look (pixels and blobs in one call) draws the same noise and finds the same.
        table = _frame(kwargs).blob_table(*window, 0.5)
        looked = [table[k : k + 4] for k in range(0, len(table), 6)]
        assert looked == [[*b.uv, b.area, b.fill] for b in expected]


def test_triangulation_agrees_to_rounding(reference):
    sim = Simulation()
    sim.reset()
    cameras = StereoVision(sim).cameras
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(500):
        p = np.array([rng.uniform(0.0, 3.0), rng.uniform(-0.8, 0.8), rng.uniform(0.4, 2.0)])
        uvs = [cam.project(p)[0] + rng.normal(0.0, 0.3, 2) for cam in cameras]
        if not all(cam.in_image(uv) for cam, uv in zip(cameras, uvs, strict=True)):
            continue
        point, rms = triangulate(cameras, uvs)
        point_ref, rms_ref = reference(triangulate, cameras, uvs)
        np.testing.assert_allclose(point, point_ref, rtol=0, atol=1e-9)
        assert rms == pytest.approx(rms_ref, abs=1e-9)
        checked += 1
    assert checked > 200


def test_the_point_covariance_agrees_to_rounding(reference):
    sim = Simulation()
    sim.reset()
    vision = StereoVision(sim)
    rng = np.random.default_rng(2)
    for _ in range(100):
        p = np.array([rng.uniform(0.0, 3.0), rng.uniform(-0.8, 0.8), rng.uniform(0.4, 2.0)])
        cov = point_covariance(vision.cameras, p, 0.09)
        np.testing.assert_array_equal(vision._covariance(vision.cameras, p), cov)
        cov_ref = reference(point_covariance, vision.cameras, p, 0.09)
        np.testing.assert_allclose(cov, cov_ref, rtol=1e-12, atol=0)


def test_a_stereo_throw_gives_the_python_record(reference):
    throw = generate_throws(1, seed=5, scenario="deflect")[0]
    fast = run_throw(throw, build_rig(vision="stereo"))
    slow = reference(lambda: run_throw(throw, build_rig(vision="stereo")))
    assert (fast.success, fast.reason, fast.sim_steps) == (
        slow.success,
        slow.reason,
        slow.sim_steps,
    )
    for name in ("pos_error_m", "rel_speed_mps", "t_catch_s", "est_pos_error_m", "cost"):
        assert getattr(fast, name) == pytest.approx(getattr(slow, name), abs=1e-9, nan_ok=True)


def test_without_a_compiler_the_python_modules_run(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("CATCHMAP_CACHE", str(tmp_path))
    native.library.cache_clear()
    try:
        assert native.library() is None
        frame = Frame(128, 128, [(60.0, 60.0, 2.0)], None, 0.05, np.random.default_rng(0))
        assert frame.blob_table(50, 50, 70, 70, 0.5) is None
        assert len(find_blobs(frame.pixels(50, 50, 70, 70), 0.5)) >= 1
        assert not list(tmp_path.glob("*.so"))
    finally:
        native.library.cache_clear()
