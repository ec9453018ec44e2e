"""l_c⁻¹ without a warm start, in closed form on the near side: the first control cycle
needs no continuation, and the far root is never taken."""

import numpy as np
import pytest

from catchmap.arm.robot import Robot
from catchmap.ball.scenarios import generate_throws
from catchmap.errors import MappingError
from catchmap.mapping.linearized import NearSideInverse
from catchmap.mapping.mapping import Mapping

MAPPING = Mapping(Robot())
INVERSE = MAPPING.near_side


def _positions():
    """Ball positions along flights of several families, every 10 ms."""
    throws = []
    for family in ("paper", "wide", "lob", "late", "deflect", "stray"):
        throws += generate_throws(6, seed=5, scenario=family)
    return np.concatenate([t.p_world[::10] for t in throws])


POSITIONS = _positions()


def test_the_wam_has_the_closed_form():
    assert INVERSE.available


def test_it_solves_l_c_exactly_and_takes_the_near_root():
    solved = 0
    for r in POSITIONS:
        q = INVERSE(r)
        if q is None:
            continue
        solved += 1
        assert np.linalg.norm(MAPPING.kin.position(q) - r) < 1e-12
        near, far = INVERSE.roots(r)
        s = MAPPING.s(q)
        assert s == pytest.approx(near, abs=1e-12) and near < far
        # The far root folds the forearm back past its closest approach to the shoulder.
        closest = -(INVERSE.p0 @ INVERSE.w0) / (INVERSE.w0 @ INVERSE.w0)
        assert s <= closest < far
    assert solved > 0.7 * len(POSITIONS)


def test_before_the_catch_it_agrees_with_continuation_from_the_surface():
    # Where the ball is still in front of the catching surface, the branch continuation
    # follows (s rising to 0) is the near root.
    compared = 0
    for r in POSITIONS[::2]:
        q = INVERSE(r)
        if q is None or MAPPING.s(q) > 0 or r[0] < 0.3:
            continue
        start = MAPPING.kin.position(MAPPING.q_surface)
        q_cont = MAPPING.q_surface.copy()
        for lam in np.linspace(0.0, 1.0, 41)[1:]:
            q_cont = MAPPING._newton(start + lam * (r - start), q_cont, 1e-9, 8)[0]
        np.testing.assert_allclose(q, q_cont, atol=1e-8)
        compared += 1
    assert compared > 40


def test_a_ball_nearer_the_shoulder_than_the_hand_comes_is_refused():
    shoulder = INVERSE.o
    assert INVERSE(shoulder + np.array([0.1, 0.0, 0.0])) is None
    with pytest.raises(MappingError, match="nearer the shoulder"):
        MAPPING.solve(shoulder + np.array([0.1, 0.0, 0.0]))


def test_an_arm_without_that_geometry_falls_back_to_continuation():
    from dataclasses import replace

    spec = replace(MAPPING.spec, q_nominal=(0.0, 0.0, 0.4, 0.0))  # J3 off zero: an offset
    inverse = NearSideInverse(Mapping(Robot(), spec).kin)
    assert not inverse.available
