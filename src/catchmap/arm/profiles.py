"""The arm's limit profiles: torque, speed and reflected inertia of one actuation of the links.

Barrett publishes no per-joint peak limits and the paper's high-speed arm is not specified,
so every figure says which profile it used (DESIGN §2).
"""

from __future__ import annotations

from dataclasses import dataclass

from catchmap.errors import InvalidParameter


@dataclass(frozen=True)
class ArmProfile:
    """Joint limits of one actuation of the arm (the links are the same for every profile).

    Attributes:
        name: the profile's name.
        tau_max: symmetric torque limit per joint in [N m], shape (4,).
        qd_max: symmetric velocity limit per joint in [rad/s], shape (4,).
        armature: reflected rotor inertia per joint in [kg m^2], shape (4,).
        source: where the numbers come from, in one line.
    """

    name: str
    tau_max: tuple[float, float, float, float]
    qd_max: tuple[float, float, float, float]
    armature: tuple[float, float, float, float]
    source: str


# Reflected motor inertias of the stock gearing (Barrett WAM, libbarrett wam4.conf rotor
# inertias times gear ratio squared), DESIGN §5. The high-speed profile keeps them: a
# conservative choice, since faster (lower-ratio) drives would reflect less inertia.
_ARMATURE_STOCK = (0.205, 0.094, 0.094, 0.035)

PROFILES: dict[str, ArmProfile] = {
    # Barrett's motor data through the stock cable drives (DESIGN §2): continuous torque
    # and no-load speed at the joint. It cannot velocity-match an 8 m/s ball: the elbow
    # alone must turn at ~30 rad/s at the catch (catchmap.mapping.mapping feasibility check).
    "stock": ArmProfile(
        name="stock",
        tau_max=(62.6, 84.2, 50.1, 26.8),
        qd_max=(2.4, 3.5, 6.0, 5.6),
        armature=_ARMATURE_STOCK,
        source="Barrett WAM motor data: continuous torque, no-load speed at the joint",
    ),
    # An assumption, not a product: the same links driven by actuators fast enough for
    # velocity-matched catches of 8-10 m/s balls.
    # Speed: the joint speed a catch requires is J_F^-1 v_ball at the crossing of the
    # catching surface, whatever the mapping's free terms are (DESIGN §1). Over 2000 seeded
    # throws of the paper scenario (`python scripts/experiments/derive_highspeed_profile.py`) its
    # maximum is (9.14, 17.02, -, 33.37) rad/s for (J1, J2, J3, J4) (median 3.1, 11.4, -,
    # 27.6; J3 is held at 0 by the mapping). The limit is that maximum times 1.3, for the
    # approach before the catch, rounded up; J3 gets J2's.
    # Torque: three times the stock continuous torque, the usual short-term peak of
    # brushless servo drives; a throw lasts under 0.5 s.
    "highspeed": ArmProfile(
        name="highspeed",
        tau_max=(187.8, 252.6, 150.3, 80.4),
        qd_max=(12.0, 23.0, 23.0, 44.0),
        armature=_ARMATURE_STOCK,
        source="assumption: speed from the catch requirement x 1.3, torque 3x stock",
    ),
}
DEFAULT_PROFILE = "highspeed"


def get_profile(name: str) -> ArmProfile:
    """The arm profile called ``name``; an unknown name is an :class:`InvalidParameter`."""
    try:
        return PROFILES[name]
    except KeyError:
        known = ", ".join(sorted(PROFILES))
        raise InvalidParameter(f"unknown arm profile {name!r}; choose one of: {known}") from None
