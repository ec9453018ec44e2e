"""One stereo exposure in one compiled call (perception/exposure.c) against the Python
path it replaces, on the same world: every measurement bit for bit, and the image noise
drawn from the same stream."""

import numpy as np
import pytest

from catchmap.ball.scenarios import generate_throws
from catchmap.evaluation.episode import build_rig, simulate
from catchmap.perception import native
from catchmap.perception.stereo import StereoVision, VisionConfig
from catchmap.sim.simulation import Simulation

pytestmark = pytest.mark.skipif(native.stereo_library() is None, reason="no compiled exposure")


class _Beside:
    """The rig's pipeline with a Python-path StereoVision beside its compiled one, looking at
    the same world; each cycle's measurements of both are kept."""

    def __init__(self, pipeline, config: VisionConfig) -> None:
        self.pipeline = pipeline
        self.python = StereoVision(pipeline.vision.sim, config, compiled=False)
        self.pairs = []

    def reset(self, seed=None) -> None:
        self.pipeline.reset(seed=seed)
        self.python.reset(seed=seed)

    def __call__(self, time_s):
        compiled, python = self.pipeline.vision.update(time_s), self.python.update(time_s)
        self.pairs.extend(zip(compiled, python, strict=True))
        assert len(compiled) == len(python)
        for m in compiled:
            self.pipeline.estimator.update(m.t_s, m.p, m.cov)
        return self.pipeline.estimator.state_at(time_s)


def _same(a, b) -> bool:
    """Whether two optional arrays are both None or equal bit for bit (NaN where NaN)."""
    if a is None or b is None:
        return a is None and b is None
    return np.array_equal(a, b, equal_nan=True)


CASES = [
    ("paper", {}),
    ("wide", dict(clutter=0.3, distractor=True, frame_loss=0.1)),
    ("deflect", dict(rate_hz=500, blur_samples=5, supersample=3, threshold=0.35, window_px=5)),
    ("lob", dict(lens_k1=0.15, lens_k2=-0.04, distortion_error=0.2)),
]


@pytest.mark.parametrize(("family", "settings"), CASES)
def test_every_measurement_is_the_python_paths_bit_for_bit(family, settings):
    config = VisionConfig(**settings)
    rig = build_rig(vision="stereo", vision_config=config)
    assert rig.sensor.vision._compiled is not None
    beside = _Beside(rig.sensor, config)
    rig.sensor = beside
    throw = generate_throws(1, seed=3, scenario=family)[0]
    simulate(rig, throw)
    assert len(beside.pairs) > 100
    for mine, theirs in beside.pairs:
        assert (mine.t_s, mine.available_s) == (theirs.t_s, theirs.available_s)
        assert _same(mine.p, theirs.p) and _same(mine.cov, theirs.cov)
        assert np.isnan(mine.rms_px) == np.isnan(theirs.rms_px)
        assert np.isnan(mine.rms_px) or mine.rms_px == theirs.rms_px
        assert all(_same(a, b) for a, b in zip(mine.uv, theirs.uv, strict=True))
    # Both drew the same numbers: the generators stand at the same place.
    assert beside.python.rng.random() == rig.sensor.pipeline.vision.rng.random()
    points = [m.p is not None for m, _ in beside.pairs]
    assert any(points) and not all(points)  # the ball seen, and not seen (entering, hidden)


def test_it_is_built_only_where_it_applies(monkeypatch):
    sim = Simulation("highspeed")
    assert StereoVision(sim)._compiled is not None
    assert StereoVision(sim, compiled=False)._compiled is None
    assert StereoVision(sim, VisionConfig(width=300, height=300))._compiled is None
    monkeypatch.setenv("CATCHMAP_NATIVE_VISION", "0")
    native.library.cache_clear()
    try:
        assert native.stereo_library() is None
        assert StereoVision(sim)._compiled is None
    finally:
        monkeypatch.delenv("CATCHMAP_NATIVE_VISION")
        native.library.cache_clear()
