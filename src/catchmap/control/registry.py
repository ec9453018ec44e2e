"""Controllers by name: what ``--controller NAME`` and ``catchmap compare`` choose from.

A factory takes ``(robot, learned, config)`` — the arm, the learned mapping of its profile
and the direct controller's :class:`catchmap.control.direct.ControllerConfig` (gains, limits'
shares, hand timing) — and returns a :class:`catchmap.control.types.Controller`. Built in:

- ``direct``: the learned direct mapping (the paper's method, the default).
- ``direct0``: the same mapping with α = 0, the paper's "unoptimized" case.
- ``predictive``: predict-then-plan, re-planned every cycle
  (:class:`catchmap.control.predictive.PredictiveController`).
- ``predict-once``: the same plan made once and never revised: the open-loop interceptor.

:func:`register_controller` adds one (in the process that runs the throws: campaign
workers are forked from it, Ray workers are not).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from catchmap.errors import InvalidParameter

Factory = Callable[..., object]


def _direct(robot, learned, config):
    from catchmap.control.direct import CatchController

    return CatchController(robot, learned, config)


def _direct0(robot, learned, config):
    from catchmap.control.direct import CatchController

    unoptimized = dataclasses.replace(learned, alpha=np.zeros_like(learned.alpha))
    return CatchController(robot, unoptimized, config)


def _predictive(robot, learned, config, once=False):
    from catchmap.control.predictive import PredictiveController, rival_config

    # The rivals' own hand (rival_config) where ``config`` leaves the hand's settings at the
    # direct controller's defaults; a value set otherwise is kept.
    return PredictiveController(robot, learned, rival_config(config), once)


def _predict_once(robot, learned, config):
    return _predictive(robot, learned, config, once=True)


CONTROLLERS: dict[str, Factory] = {
    "direct": _direct,
    "direct0": _direct0,
    "predictive": _predictive,
    "predict-once": _predict_once,
}


def register_controller(name: str, factory: Factory) -> None:
    """Make ``factory(robot, learned, config)`` available as controller ``name``."""
    if not name or not isinstance(name, str) or "," in name:
        raise InvalidParameter(f"a controller's name must be a word without commas, got {name!r}")
    CONTROLLERS[name] = factory


def make_controller(name: str, robot, learned, config=None):
    """The controller called ``name`` for this arm and mapping."""
    from catchmap.control.direct import ControllerConfig

    if name not in CONTROLLERS:
        raise InvalidParameter(
            f"no controller {name!r}; choose one of {', '.join(CONTROLLERS)} "
            "(or register yours with catchmap.control.registry.register_controller)"
        )
    return CONTROLLERS[name](robot, learned, config or ControllerConfig())
