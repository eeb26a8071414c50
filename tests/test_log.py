"""The log's columns and docs/log.md, which explains them."""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import pytest

from cabclean.log import log_columns, log_reference

DOC = Path(__file__).parents[1] / "docs" / "log.md"

# The columns as the log wrote them before they were explained beside their names, with
# ``true_link_force_n`` since (issue 30): a change here changes every log.
COLUMNS_OF_TWO_JOINTS = (
    "t_s", "phase", "patch_index", "pass_index", "setpoint_n",
    "sensor_fx_n", "sensor_fy_n", "sensor_fz_n", "sensor_mx_nm", "sensor_my_nm", "sensor_mz_nm",
    "sensor_raw_fx_n", "sensor_raw_fy_n", "sensor_raw_fz_n",
    "px_m", "py_m", "pz_m", "zx", "zy", "zz", "xx", "xy", "xz", "pad_top_m",
    "ref_u_m", "ref_v_m", "pos_u_m", "pos_v_m", "pos_depth_m",
    "true_force_n", "true_nx", "true_ny", "true_nz", "true_fx_n", "true_fy_n", "true_fz_n",
    "true_pad_nx", "true_pad_ny", "true_pad_nz", "true_depth_m", "true_pad_depth_m",
    "true_contact_top_m", "true_link_force_n", "q0_rad", "q1_rad", "tau0_nm", "tau1_nm",
)  # fmt: skip


def documented_columns(n_joints: int) -> list[str]:
    """The names in the first cell of each row of docs/log.md's table, ``{i}`` expanded."""
    names = []
    for line in DOC.read_text().splitlines():
        if not line.startswith("| `"):
            continue
        for name in re.findall(r"`([^`]+)`", line.split("|")[1]):
            names += [name.format(i=i) for i in range(n_joints)] if "{i}" in name else [name]
    return names


def test_the_columns_are_those_the_log_always_had() -> None:
    assert log_columns(2) == COLUMNS_OF_TWO_JOINTS


def test_the_log_reference_in_docs_is_current() -> None:
    regenerate = (
        "docs/log.md is stale: python -c 'from cabclean.log import "
        'log_reference as r; print(r(), end="")\' > docs/log.md'
    )
    assert DOC.read_text() == log_reference(), regenerate


@pytest.mark.parametrize("n_joints", [6, 7])
def test_every_column_is_documented_exactly_once(n_joints: int) -> None:
    counts = Counter(documented_columns(n_joints))
    assert {name: counts[name] for name in log_columns(n_joints)} == dict.fromkeys(
        log_columns(n_joints), 1
    )


@pytest.mark.parametrize("n_joints", [6, 7])
def test_no_documented_column_is_missing_from_the_log(n_joints: int) -> None:
    assert set(documented_columns(n_joints)) <= set(log_columns(n_joints))


def test_a_documented_row_gives_the_unit_and_frame() -> None:
    assert "| `sensor_fx_n`, `sensor_fy_n`, `sensor_fz_n` | N | S (tool axes) |" in DOC.read_text()
