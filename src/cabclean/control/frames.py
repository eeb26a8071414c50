"""Skew matrices and wrench transforms between the frames 0, N, F and S (Eq. 8-13).

A wrench is ``[force; moment]`` (6,). ``P_ab`` moves a wrench given about frame b's origin to
frame a's origin without rotating it (Eq. 10); ``T(R)`` rotates both halves (Eq. 9).
"""

from __future__ import annotations

import numpy as np

from cabclean.jit import kernel


def skew(a: np.ndarray) -> np.ndarray:
    """``[a]x`` of Eq. 11: ``skew(a) @ b == np.cross(a, b)``."""
    x, y, z = a.tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@kernel(inline=True)
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors, in the kernels (where ``np.cross`` is not to be had)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def rotation_transform(R_ab: np.ndarray) -> np.ndarray:
    """``aT_b`` of Eq. 9: re-expresses a wrench given in frame b's axes in frame a's axes."""
    T = np.zeros((6, 6))
    T[:3, :3] = R_ab
    T[3:, 3:] = R_ab
    return T


def shift_transform(p_ab: np.ndarray) -> np.ndarray:
    """``aP_b`` of Eq. 10: moves a wrench from b's origin to a's origin (same axes).

    ``p_ab`` is b's origin seen from a; the moment about a's origin gains ``p_ab x f``.
    """
    P = np.eye(6)
    P[3:, :3] = skew(p_ab)
    return P


def sensor_wrench_to_reference(
    wrench_F: np.ndarray, R_0N: np.ndarray, p_NF: np.ndarray, R_NF: np.ndarray | None = None
) -> np.ndarray:
    """``0f = 0T_N NP_F Ff`` (Eq. 8): a wrench read in F, about N's origin, in world axes.

    ``R_NF`` (identity when the sensor is mounted square to the flange) first turns the reading
    into N's axes, as the paper's Eq. 8 assumes.
    """
    wrench_NF = wrench_F if R_NF is None else rotation_transform(R_NF) @ wrench_F
    return rotation_transform(R_0N) @ shift_transform(p_NF) @ wrench_NF


def desired_wrench_to_reference(force_n: float, R_0N: np.ndarray, p_NS: np.ndarray) -> np.ndarray:
    """``0f_d = 0T_N NP_S Sf_d`` with ``Sf_d = [0, 0, Fd, 0, 0, 0]`` (Eq. 12-13), about N."""
    wrench_S = np.array([0.0, 0.0, force_n, 0.0, 0.0, 0.0])
    return rotation_transform(R_0N) @ shift_transform(p_NS) @ wrench_S


@kernel(inline=True)
def applied_wrench_from_reading(reading_F: np.ndarray, gravity_F: np.ndarray) -> np.ndarray:
    """The wrench the tool applies on the surface, in frame F, from the sensor's reading.

    The sensor reads what the tool exerts on it: its weight plus the reaction of the contact.
    Removing the weight and flipping the sign gives the action on the surface (docs/design.md: the
    one place where that sign flips).
    """
    return gravity_F - reading_F


def gravity_map_F(mass_kg: float, com_F: np.ndarray) -> np.ndarray:
    """(6, 3) map from the world's vertical seen in F (``R_0F[2]``) to the tool's weight wrench.

    The weight ``-m g R_0F^T e_z`` acts at the centre of mass ``com_F``; about F's origin it
    carries the moment ``com_F x weight``.
    """
    return (-9.81 * mass_kg) * np.vstack([np.eye(3), skew(com_F)])


def gravity_wrench_F(mass_kg: float, com_F: np.ndarray, R_0F: np.ndarray) -> np.ndarray:
    """The tool's weight as the sensor reads it, about F's origin in F's axes."""
    return gravity_map_F(mass_kg, com_F) @ R_0F[2]  # R_0F^T e_z is the third row of R_0F
