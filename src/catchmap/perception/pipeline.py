"""What the controller sees: a :class:`BallState` each control cycle, from cameras and the
estimator, or (ideal vision) the simulation's own ball state."""

from __future__ import annotations

from catchmap.ball.flight import acceleration
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.control.types import BallState
from catchmap.perception.estimator import BallEstimator, EstimatorConfig
from catchmap.perception.stereo import StereoVision, VisionConfig

# What a controller can be given to see: the truth, or cameras and the estimator.
VISION_MODES = ("ideal", "stereo", "rendered")


class VisionPipeline:
    """Cameras and estimator behind the controller's ball-state interface: call it once per
    control cycle with the current time."""

    def __init__(self, vision, estimator: BallEstimator) -> None:
        self.vision, self.estimator = vision, estimator

    def reset(self, seed: int | None = None) -> None:
        """Before a throw: no frames queued, no track; ``seed`` reseeds the image noise."""
        self.vision.reset(seed=seed)
        self.estimator.reset()

    def __call__(self, time_s: float) -> BallState:
        for m in self.vision.update(time_s):
            self.estimator.update(m.t_s, m.p, m.cov)
        return self.estimator.state_at(time_s)


class IdealVision:
    """The ball's true state from the simulation, with the flight model's acceleration."""

    def __init__(self, sim, ball: BallParams = DEFAULT_BALL) -> None:
        self.sim, self.ball = sim, ball

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget: the truth has no state."""

    def __call__(self, time_s: float) -> BallState:
        v = self.sim.ball_velocity()
        return BallState(time_s, self.sim.ball_position(), v, acceleration(v, self.ball))


def make_pipeline(
    sim, vision: str, vision_config=None, estimator_config=None, ball: BallParams = DEFAULT_BALL
):
    """Cameras of ``sim`` in mode ``vision`` feeding a ball estimator."""
    cameras = StereoVision(sim, vision_config or VisionConfig(), mode=vision)
    return VisionPipeline(cameras, BallEstimator(estimator_config or EstimatorConfig(), ball))
