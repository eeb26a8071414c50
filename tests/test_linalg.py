"""The kernels' small products (``cabclean.linalg``) and Cholesky solve, against NumPy.

The kernels pass them views as well as whole arrays (a transposed rotation, a matrix's first
columns), so each product is checked on both; NumPy's ``@`` is the independent reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from cabclean.control.opspace import cholesky_solve
from cabclean.linalg import dot, mat_mat, mat_vec

RNG = np.random.default_rng(14)
A_6x7 = RNG.normal(size=(6, 7))
B_7x5 = RNG.normal(size=(7, 5))
B_6x5 = RNG.normal(size=(6, 5))
X_7 = RNG.normal(size=7)
X_6 = RNG.normal(size=6)
VIEWS = {"whole": lambda a: a, "transposed twice": lambda a: a.T.copy().T}


def test_dot_equals_numpy_on_a_strided_view() -> None:
    column = A_6x7[:, 2]  # stride of a row
    assert dot(column, X_6) == pytest.approx(float(column @ X_6), rel=1e-14)


@pytest.mark.parametrize("view", VIEWS)
def test_mat_vec_equals_numpy(view: str) -> None:
    A = VIEWS[view](A_6x7)
    np.testing.assert_allclose(mat_vec(A, X_7), A @ X_7, rtol=1e-13, atol=1e-13)


def test_mat_vec_takes_the_first_columns_of_a_matrix() -> None:
    e_uv = A_6x7[:, :2]  # as the supervisor passes a plane's u and v axes
    np.testing.assert_allclose(mat_vec(e_uv, X_7[:2]), e_uv @ X_7[:2], rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("view", VIEWS)
def test_mat_vec_of_a_transposed_view_equals_numpy(view: str) -> None:
    A = VIEWS[view](A_6x7)
    np.testing.assert_allclose(mat_vec(A.T, X_6), A.T @ X_6, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("view", VIEWS)
def test_mat_mat_equals_numpy(view: str) -> None:
    A = VIEWS[view](A_6x7)
    np.testing.assert_allclose(mat_mat(A, B_7x5), A @ B_7x5, rtol=1e-13, atol=1e-13)


def test_mat_mat_takes_a_transposed_view() -> None:
    np.testing.assert_allclose(mat_mat(B_7x5.T, A_6x7.T), B_7x5.T @ A_6x7.T, atol=1e-13)


@pytest.mark.parametrize("view", VIEWS)
def test_mat_mat_of_a_transposed_view_equals_numpy(view: str) -> None:
    A = VIEWS[view](A_6x7)
    np.testing.assert_allclose(mat_mat(A.T, B_6x5), A.T @ B_6x5, rtol=1e-13, atol=1e-13)


def test_cholesky_solve_solves_a_positive_definite_system() -> None:
    Q = RNG.normal(size=(6, 6))
    A = Q @ Q.T + 6.0 * np.eye(6)
    X = cholesky_solve(A, B_6x5, "not definite")
    np.testing.assert_allclose(A @ X, B_6x5, atol=1e-12)


def test_cholesky_solve_takes_a_transposed_right_hand_side() -> None:
    Q = RNG.normal(size=(7, 7))
    A = Q @ Q.T + 7.0 * np.eye(7)
    X = cholesky_solve(A, A_6x7.T, "not definite")  # as task_dynamics passes J^T
    np.testing.assert_allclose(A @ X, A_6x7.T, atol=1e-12)


def test_cholesky_solve_names_a_matrix_that_is_not_positive_definite() -> None:
    indefinite = np.diag([1.0, -1.0, 1.0])
    with pytest.raises(np.linalg.LinAlgError, match="the inertia is not positive definite"):
        cholesky_solve(indefinite, np.eye(3), "the inertia is not positive definite")
