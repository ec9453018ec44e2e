"""Controllers by name: what ``--controller NAME`` and ``catchmap compare`` choose from.

A factory takes ``(robot, learned, config)`` — the arm, the learned mapping of its profile
and the direct controller's :class:`catchmap.control.direct.ControllerConfig` (gains, limits'
shares, hand timing) — and returns a :class:`catchmap.control.types.Controller`. Built in:

- ``direct``: the learned direct mapping (the paper's method, the default).
- ``direct0``: the same mapping with α = 0, the paper's "unoptimized" case.
- ``predictive``: predict-then-plan, re-planned every cycle
  (:class:`catchmap.control.predictive.PredictiveController`).
- ``predict-once``: the same plan made once and never revised: the open-loop interceptor.
- ``intercept``: predict-then-plan as the field builds it, the intercept chosen anywhere
  in reach on the predicted flight, plans checked by inverse dynamics
  (:class:`catchmap.control.intercept.InterceptController`).
- ``intercept-oracle``: the same fed the true flight, meant as its upper bound (an
  analysis controller: it reads the simulator's truth).

Every one of them takes the same :class:`ControllerConfig`: the same servo gains, limits'
shares and hand (closing lead, on-palm catch, follow-through, brake).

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
    from catchmap.control.predictive import PredictiveController

    return PredictiveController(robot, learned, config, once)


def _predict_once(robot, learned, config):
    return _predictive(robot, learned, config, once=True)


def _intercept(robot, learned, config):
    from catchmap.control.intercept import InterceptController

    return InterceptController(robot, learned, config)


def _intercept_oracle(robot, learned, config):
    from catchmap.control.intercept import InterceptOracle

    return InterceptOracle(robot, learned, config)


CONTROLLERS: dict[str, Factory] = {
    "direct": _direct,
    "direct0": _direct0,
    "predictive": _predictive,
    "predict-once": _predict_once,
    "intercept": _intercept,
    "intercept-oracle": _intercept_oracle,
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
