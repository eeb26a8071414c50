"""The transfer between stations, with the rail's move overlapped (``task.rail_overlap``).

A stand-in job holds what the transfer reads: the cab's plane (the world's x-z plane, its normal
along +y into the surface), the transfer depth and the rail's axis (along x, across the cab). The
carriage follows a trapezoid from where it stood once the transfer asks for its target, so the
tool's target in the world is checked against the base's own motion: on the moving base the
park and the traverse never bring the tool nearer the surface, the tool waits at the traverse's
end for the rail, and the transfer ends where the sequential one does, sooner.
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
RAIL_FROM_M, RAIL_TO_M = 0.4, 1.2  # the carriage's coordinates, m
PLANE = ReferencePlane(
    origin_m=np.zeros(3), R_0P=np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
)
JOB: Any = SimpleNamespace(
    cab_plane=PLANE, transfer_depth_m=-0.25, rail_axis_0=np.array([1.0, 0.0, 0.0])
)
LIFTED_0 = np.array([0.1, -0.05, 1.5])  # the tool after the last patch's lift-off, 5 cm out
NEXT_START_0 = np.array([0.1 + (RAIL_TO_M - RAIL_FROM_M) + 0.3, -0.05, 1.1])  # across and down


def observation(t_s: float, p_0S: np.ndarray) -> Observation:
    zero = np.zeros(6)
    return Observation(
        t_s, p_0S, np.eye(3), zero, zero[:3], 0.0, False, zero, zero, np.zeros((6, 2)), zero,
        zero,
    )  # fmt: skip


def transfer_run(overlap: bool) -> dict[str, np.ndarray]:
    """Step a transfer to its end, the tool on its target, the carriage riding once asked."""
    task = TaskConfig(free_motion="ruckig", rail_overlap=overlap)
    transfer = _Transfer(JOB, observation(0.0, LIFTED_0), RAIL_TO_M, NEXT_START_0, task,
                         rail_at_m=RAIL_FROM_M)  # fmt: skip
    move, started_s = TrapezoidMove.plan(RAIL_TO_M - RAIL_FROM_M, 0.5, 0.5), None
    p_0, t_s, rows = LIFTED_0.copy(), 0.0, []
    for _ in range(20_000):
        if transfer.rail_moving and started_s is None:
            started_s = t_s
        rail_m = RAIL_FROM_M + (0.0 if started_s is None else move.at(t_s - started_s)[0])
        command, ended = transfer.step(observation(t_s, p_0), rail_m, DT_S)
        p_0 = command.target.p_0
        rows.append((t_s, rail_m, *p_0, int(command.phase)))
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


def test_the_tool_never_nears_the_surface_while_the_base_moves(overlapped) -> None:
    riding = np.flatnonzero(np.diff(overlapped["rail_m"]) != 0.0) + 1
    depth_m = overlapped["p_0"][:, 1]  # along the cab's normal, into the surface
    assert len(riding) > 1000
    assert np.all(np.diff(depth_m[riding]) <= 1e-12)


def test_the_rail_rides_from_the_park_moves_first_step(overlapped, sequential) -> None:
    assert overlapped["rail_m"][1] > RAIL_FROM_M
    assert sequential["rail_m"][np.flatnonzero(sequential["phase"] == Phase.RAIL)[0]] == RAIL_FROM_M


def test_the_transfer_ends_where_the_sequential_one_does_and_sooner(overlapped, sequential) -> None:
    np.testing.assert_allclose(overlapped["p_0"][-1], sequential["p_0"][-1], atol=1e-9)
    np.testing.assert_allclose(overlapped["p_0"][-1], [NEXT_START_0[0], -0.25, NEXT_START_0[2]],
                               atol=1e-9)  # fmt: skip
    assert overlapped["t_s"][-1] < sequential["t_s"][-1] - 0.5


def test_the_transfer_waits_for_the_rail_in_position_and_settled(overlapped) -> None:
    """Here the traverse ends before the rail arrives: the tool waits (``Phase.RAIL``), held
    on the moving base, until the rail has been in position for ``RAIL_SETTLE_S``."""
    near = np.abs(overlapped["rail_m"] - RAIL_TO_M) < RAIL_IN_POSITION_M
    in_position_s = overlapped["t_s"][np.argmax(near)]
    assert overlapped["t_s"][-1] == pytest.approx(in_position_s + RAIL_SETTLE_S, abs=2 * DT_S)
    waiting = overlapped["phase"] == Phase.RAIL
    assert waiting.any() and np.all(np.diff(np.flatnonzero(waiting)) == 1)
    assert waiting[-2]
    np.testing.assert_allclose(np.ptp(overlapped["p_0"][waiting][:, 1:], axis=0), 0.0, atol=1e-12)
