"""Computed torque plus PD, saturated at the limits: how every phase's reference becomes a
torque."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Reference:
    """A desired joint motion at one instant: q [rad], qd [rad/s], qdd [rad/s²], shape (m,)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True)
class Servo:
    """Joint-space tracking of a reference with the arm's torque limits.

    Attributes:
        kp: proportional gain per joint [N m/rad]. kd: derivative gain [N m s/rad].
        tau_max: symmetric torque limit per joint [N m].
    """

    kp: np.ndarray
    kd: np.ndarray
    tau_max: np.ndarray

    def torque(
        self,
        tau_ff: np.ndarray,
        q_ref: np.ndarray,
        qd_ref: np.ndarray,
        q: np.ndarray,
        qd: np.ndarray,
    ) -> np.ndarray:
        """``τ_ff + K_p (q_ref − q) + K_d (q̇_ref − q̇)``, clipped to ±τ_max [N m], shape (m,).

        Args:
            tau_ff: feed-forward torque (inverse dynamics of the reference, or gravity) [N m].
            q_ref, qd_ref: the reference; q, qd: the measured joints.
        """
        tau = tau_ff + self.kp * (q_ref - q) + self.kd * (qd_ref - qd)
        tau_max = self.tau_max
        return np.minimum(np.maximum(tau, -tau_max), tau_max)  # np.clip, without its dispatch
