"""Panel gaps found in a scan (issue 30, item 4): lines of deep returns, judged against the truth.

The scans are ``cabclean scan``'s (``sim.scanner``) of the default front with and without panel
gaps; the gaps found are compared with the ones cut into the true surface.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cabclean.config import ConfigError, RegionConfig, ScanConfig, load_config
from cabclean.metrics.scan import scan_gaps_found
from cabclean.planning.job import plan_job
from cabclean.prior import vertical_plane
from cabclean.scan_gaps import find_scan_gaps
from cabclean.sim.scanner import scan_surface, write_scan
from cabclean.sim.surfaces import build_surface

GAPS = [  # one vertical gap and one horizontal, 8 mm wide and 20 mm deep
    "surface.resolution_m=0.004",
    "surface.cab_front.panel_gap_u_m=[0.6]",
    "surface.cab_front.panel_gap_v_m=[1.5]",
]
TARGET = RegionConfig(u_min_m=-1.25, u_max_m=1.25, v_min_m=0.5, v_max_m=1.99)
EXACT = {"registration_error_m": 0.0, "registration_error_deg": 0.0}  # where the truth is


def _scan(overrides: list[str], **keys: object) -> np.ndarray:
    surface = build_surface(load_config(None, overrides).surface, vertical_plane())
    return scan_surface(surface, ScanConfig.model_validate(keys)).points_0


def test_a_vertical_and_a_horizontal_gap_are_found_where_they_are() -> None:
    gaps = find_scan_gaps(_scan(GAPS, **EXACT), vertical_plane(), TARGET)
    assert gaps.u_m == pytest.approx((0.6,), abs=0.005)
    assert gaps.v_m == pytest.approx((1.5,), abs=0.005)


def test_the_gaps_are_found_through_5_mm_of_noise_and_25_percent_holes() -> None:
    points_0 = _scan(GAPS, noise_m=0.005, hole_fraction=0.25, seed=3, **EXACT)
    gaps = find_scan_gaps(points_0, vertical_plane(), TARGET)
    assert gaps.u_m == pytest.approx((0.6,), abs=0.005)
    assert gaps.v_m == pytest.approx((1.5,), abs=0.005)


def test_a_rough_scan_of_a_front_without_gaps_has_none() -> None:
    # 5 mm of noise and 25 % holes over the headlights' domes, the lean-back's start and the
    # outline's edges, with the scanner's misregistration.
    points_0 = _scan([], noise_m=0.005, hole_fraction=0.25, seed=3)
    gaps = find_scan_gaps(points_0, vertical_plane(), TARGET)
    assert (gaps.u_m, gaps.v_m) == ((), ())


def test_a_step_is_no_gap() -> None:
    # The surface 15 mm deeper for u beyond 0.62 m: deeper returns along a line, but on one
    # side only, where most of each return's neighbours lie too.
    points_0 = _scan(["surface.step_m=0.015"], **EXACT)
    gaps = find_scan_gaps(points_0, vertical_plane(), TARGET)
    assert (gaps.u_m, gaps.v_m) == ((), ())


def test_the_job_told_to_find_the_gaps_excludes_the_ones_found(tmp_path: Path) -> None:
    scan = tmp_path / "gaps.npy"
    write_scan(_scan(GAPS, **EXACT), scan)
    job = plan_job(load_config(None, [f"prior.scan={scan}", "prior.scan_gaps=true"])).job
    assert job.gap_u_m == pytest.approx((0.6,), abs=0.005)
    assert job.gap_v_m == pytest.approx((1.5,), abs=0.005)
    assert job.gap_width_m == pytest.approx(0.01 + 0.01)  # the default width, 5 mm either side


def test_finding_gaps_without_a_scan_is_an_error_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"prior\.scan_gaps: .* prior\.scan names none"):
        plan_job(load_config(None, ["prior.scan_gaps=true"]))


def test_the_gaps_found_are_judged_against_the_true_ones() -> None:
    # u: -0.6 found 4 mm off, 0.6 missed, 0.3 found where there is none; v: 1.5 found 1 mm off.
    figures = scan_gaps_found(((-0.6, 0.6), (1.5,)), ((-0.604, 0.3), (1.501,)))
    assert (figures["missed_u"], figures["false_u"]) == (1, 1)
    assert (figures["missed_v"], figures["false_v"]) == (0, 0)
    assert figures["max_position_error_m"] == pytest.approx(0.004)
