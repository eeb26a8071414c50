"""The transfer between stations, with the rail's move overlapped (``task.rail_overlap``).

A stand-in job holds what the transfer reads: the cab's plane (the world's x-z plane, its normal
along +y into the surface), the transfer depth and the rail's axis (along x, across the cab). The
carriage follows a trapezoid from where it stood once the transfer asks for its target, so the
tool's target in the world is checked against the base's own motion: the base rides only once
the park has brought the tool to the transfer depth, the tool keeps that depth while it rides,
waits at the traverse's end for a long rail move, and the transfer ends where the sequential
one does, sooner.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from cabclean.config import TaskConfig
from cabclean.planning.stations import RAIL_SETTLE_S
from cabclean.planning.supervisor import Observation, Phase
from cabclean.prior import ReferencePlane
from cabclean.rail import TrapezoidMove
from cabclean.stack import RAIL_IN_POSITION_M, _Transfer

DT_S = 0.001
RAIL_FROM_M = 0.4  # the carriage's coordinate, m, before the transfer
LONG_M, SHORT_M = 0.8, 0.05  # rail moves longer and shorter than the traverse
PLANE = ReferencePlane(
    origin_m=np.zeros(3), R_0P=np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
)
JOB: Any = SimpleNamespace(
    cab_plane=PLANE, transfer_depth_m=-0.25, rail_axis_0=np.array([1.0, 0.0, 0.0])
)
LIFTED_0 = np.array([0.1, -0.05, 1.5])  # the tool after the last patch's lift-off, 5 cm out
TRANSFER_DEPTH_M = JOB.transfer_depth_m


def observation(t_s: float, p_0S: np.ndarray) -> Observation:
    zero = np.zeros(6)
    return Observation(
        t_s, p_0S, np.eye(3), zero, zero[:3], 0.0, False, zero, zero, np.zeros((6, 2)), zero,
        zero,
    )  # fmt: skip


def next_start_0(rail_m: float) -> np.ndarray:
    """The next patch's approach start, across (by the rail's move and 0.3 m) and down."""
    return np.array([0.1 + rail_m + 0.3, -0.05, 1.1])


def transfer_run(overlap: bool, rail_m: float = LONG_M) -> dict[str, np.ndarray]:
    """Step a transfer with a rail move of ``rail_m`` to its end, the tool on its target, the
    carriage riding once asked."""
    task = TaskConfig(free_motion="ruckig", rail_overlap=overlap)
    transfer = _Transfer(JOB, observation(0.0, LIFTED_0), RAIL_FROM_M + rail_m,
                         next_start_0(rail_m), task, rail_at_m=RAIL_FROM_M)  # fmt: skip
    move, started_s = TrapezoidMove.plan(rail_m, 0.5, 0.5), None
    p_0, t_s, rows = LIFTED_0.copy(), 0.0, []
    for _ in range(20_000):
        if transfer.rail_commanded and started_s is None:
            started_s = t_s
        carriage_m = RAIL_FROM_M + (0.0 if started_s is None else move.at(t_s - started_s)[0])
        command, ended = transfer.step(observation(t_s, p_0), carriage_m, DT_S)
        p_0 = command.target.p_0
        rows.append((t_s, carriage_m, *p_0, int(command.phase)))
        if ended:
            break
        t_s += DT_S
    table = np.array(rows)
    return {"t_s": table[:, 0], "rail_m": table[:, 1], "p_0": table[:, 2:5],
            "phase": table[:, 5].astype(int)}  # fmt: skip


@pytest.fixture(scope="module")
def overlapped() -> dict[str, np.ndarray]:
    return transfer_run(True)


@pytest.fixture(scope="module")
def sequential() -> dict[str, np.ndarray]:
    return transfer_run(False)


def riding(run: dict[str, np.ndarray]) -> np.ndarray:
    """The rows in which the carriage has moved since the row before."""
    return np.flatnonzero(np.diff(run["rail_m"]) != 0.0) + 1


def test_the_base_rides_only_with_the_tool_at_the_transfer_depth(overlapped) -> None:
    """The park backs the tool out to the transfer depth before the rail rides (the tool 5 cm
    off the surface moves with the base no more than in the sequential transfer)."""
    depth_m = overlapped["p_0"][:, 1]  # along the cab's normal, into the surface
    assert len(riding(overlapped)) > 1000
    np.testing.assert_allclose(depth_m[riding(overlapped)], TRANSFER_DEPTH_M, atol=1e-9)
    assert depth_m[0] > TRANSFER_DEPTH_M + 0.04  # it began 5 cm off the surface


def test_the_rail_rides_from_the_parks_end_before_the_sequential_one_would(
    overlapped, sequential
) -> None:
    first = riding(overlapped)[0]
    assert overlapped["p_0"][first - 1, 1] == pytest.approx(TRANSFER_DEPTH_M, abs=1e-9)
    assert overlapped["phase"][first] == Phase.MOVE  # the traverse is under way
    assert sequential["phase"][riding(sequential)[0]] == Phase.RAIL


def test_the_transfer_ends_where_the_sequential_one_does_and_sooner(overlapped, sequential) -> None:
    np.testing.assert_allclose(overlapped["p_0"][-1], sequential["p_0"][-1], atol=1e-9)
    expected_0 = next_start_0(LONG_M)
    np.testing.assert_allclose(
        overlapped["p_0"][-1], [expected_0[0], TRANSFER_DEPTH_M, expected_0[2]], atol=1e-9
    )
    assert overlapped["t_s"][-1] < sequential["t_s"][-1] - 0.5


def test_the_transfer_waits_for_a_long_rail_move_in_position_and_settled(overlapped) -> None:
    """Here the traverse ends before the rail arrives: the tool waits (``Phase.RAIL``), held
    on the moving base, until the rail has been in position for ``RAIL_SETTLE_S``."""
    near = np.abs(overlapped["rail_m"] - (RAIL_FROM_M + LONG_M)) < RAIL_IN_POSITION_M
    in_position_s = overlapped["t_s"][np.argmax(near)]
    assert overlapped["t_s"][-1] == pytest.approx(in_position_s + RAIL_SETTLE_S, abs=2 * DT_S)
    waiting = overlapped["phase"] == Phase.RAIL
    assert waiting.any() and np.all(np.diff(np.flatnonzero(waiting)) == 1)
    assert waiting[-2]
    np.testing.assert_allclose(np.ptp(overlapped["p_0"][waiting][:, 1:], axis=0), 0.0, atol=1e-12)


def test_after_a_short_rail_move_the_transfer_ends_with_its_traverse() -> None:
    """The rail settles before the traverse ends: no wait, the traverse's end in the world
    where the sequential transfer's is."""
    short, sequential = transfer_run(True, SHORT_M), transfer_run(False, SHORT_M)
    assert not np.any(short["phase"] == Phase.RAIL)
    np.testing.assert_allclose(short["p_0"][-1], sequential["p_0"][-1], atol=1e-9)
    assert short["t_s"][-1] < sequential["t_s"][-1]
