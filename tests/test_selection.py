"""Selection matrices of Eq. 14-15 in the world frame, and the orientation error.

Motion is controlled along tool x, y and about tool z; force along tool z and the moments about
tool x, y. With ``R = R_0N`` the tool axes in the world are the columns of ``R``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from cabclean.control.hybrid import motion_selection, rotation_error

quaternion = st.tuples(*[st.floats(-1.0, 1.0) for _ in range(4)]).filter(
    lambda q: float(np.linalg.norm(q)) > 0.1
)
rotation = quaternion.map(lambda q: Rotation.from_quat(q).as_matrix())
unit_axis = (
    st.tuples(*[st.floats(-1.0, 1.0) for _ in range(3)])
    .filter(lambda k: float(np.linalg.norm(k)) > 0.1)
    .map(lambda k: np.array(k) / np.linalg.norm(k))
)


def linear(v: np.ndarray) -> np.ndarray:
    return np.concatenate([v, np.zeros(3)])


def angular(w: np.ndarray) -> np.ndarray:
    return np.concatenate([np.zeros(3), w])


# --- Omega and Omega_bar --------------------------------------------------------------------


@given(rotation)
def test_motion_selection_is_an_orthogonal_projector(R: np.ndarray) -> None:
    Omega = motion_selection(R)
    np.testing.assert_allclose(Omega @ Omega, Omega, atol=1e-12)
    np.testing.assert_allclose(Omega, Omega.T, atol=1e-12)


@given(rotation)
def test_motion_selection_annihilates_tool_z_and_keeps_tool_x_y(R: np.ndarray) -> None:
    Omega = motion_selection(R)
    np.testing.assert_allclose(Omega @ linear(R[:, 2]), 0.0, atol=1e-12)
    np.testing.assert_allclose(Omega @ linear(R[:, 0]), linear(R[:, 0]), atol=1e-12)
    np.testing.assert_allclose(Omega @ linear(R[:, 1]), linear(R[:, 1]), atol=1e-12)


@given(rotation)
def test_force_selection_keeps_tool_z_and_annihilates_tool_x_y(R: np.ndarray) -> None:
    Omega_bar = np.eye(6) - motion_selection(R)
    np.testing.assert_allclose(Omega_bar @ linear(R[:, 2]), linear(R[:, 2]), atol=1e-12)
    np.testing.assert_allclose(Omega_bar @ linear(R[:, 0]), 0.0, atol=1e-12)
    np.testing.assert_allclose(Omega_bar @ linear(R[:, 1]), 0.0, atol=1e-12)


@given(rotation)
def test_motion_selection_keeps_rotation_about_tool_z_only(R: np.ndarray) -> None:
    Omega = motion_selection(R)
    np.testing.assert_allclose(Omega @ angular(R[:, 2]), angular(R[:, 2]), atol=1e-12)
    np.testing.assert_allclose(Omega @ angular(R[:, 0]), 0.0, atol=1e-12)
    np.testing.assert_allclose(Omega @ angular(R[:, 1]), 0.0, atol=1e-12)


@given(rotation)
def test_force_selection_keeps_moments_about_tool_x_y(R: np.ndarray) -> None:
    Omega_bar = np.eye(6) - motion_selection(R)
    np.testing.assert_allclose(Omega_bar @ angular(R[:, 0]), angular(R[:, 0]), atol=1e-12)
    np.testing.assert_allclose(Omega_bar @ angular(R[:, 1]), angular(R[:, 1]), atol=1e-12)
    np.testing.assert_allclose(Omega_bar @ angular(R[:, 2]), 0.0, atol=1e-12)


@given(rotation)
def test_selection_does_not_mix_linear_and_angular(R: np.ndarray) -> None:
    Omega = motion_selection(R)
    np.testing.assert_array_equal(Omega[:3, 3:], 0.0)
    np.testing.assert_array_equal(Omega[3:, :3], 0.0)


# --- orientation error ------------------------------------------------------------------------


@given(rotation, unit_axis, st.floats(-np.pi + 1e-3, np.pi - 1e-3))
def test_rotation_error_is_the_rotation_vector_between_poses(
    R: np.ndarray, k: np.ndarray, theta: float
) -> None:
    R_desired = Rotation.from_rotvec(theta * k).as_matrix() @ R  # turned about world axis k
    np.testing.assert_allclose(R @ rotation_error(R_desired, R), theta * k, atol=1e-7)


@given(rotation, unit_axis, st.floats(1e-9, 1e-4), st.sampled_from([-1.0, 1.0]))
def test_rotation_error_near_half_turn_has_the_right_axis_and_sign(
    R: np.ndarray, k: np.ndarray, gap: float, sign: float
) -> None:
    theta = sign * (np.pi - gap)
    R_desired = Rotation.from_rotvec(theta * k).as_matrix() @ R
    np.testing.assert_allclose(R @ rotation_error(R_desired, R), theta * k, atol=1e-6)


@pytest.mark.parametrize("gap", [1e-5, 5e-5, 9e-5])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rotation_error_near_half_turn_about_a_tool_axis_is_exact(axis: int, gap: float) -> None:
    k = np.eye(3)[axis]
    theta = np.pi - gap
    R_desired = Rotation.from_rotvec(theta * k).as_matrix()
    np.testing.assert_allclose(rotation_error(R_desired, np.eye(3)), theta * k, atol=1e-6)


@given(rotation)
def test_rotation_error_vanishes_at_the_target(R: np.ndarray) -> None:
    np.testing.assert_allclose(rotation_error(R, R), 0.0, atol=1e-9)
