"""The touch map fed forward (issue 15, item 3): the learned surface's motion along a raster."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cabclean.config import ConfigError, ControlConfig, RegionConfig, ToolConfig
from cabclean.control.hybrid import HybridController, SurfaceMotion
from cabclean.control.tool import ToolModel
from cabclean.planning.learned_surface import load_learned_surface, surface_ahead
from cabclean.planning.raster import plan_raster
from cabclean.planning.touch_map import TouchMap
from cabclean.prior import vertical_plane

MAP_REGION = RegionConfig(u_min_m=-0.3, u_max_m=0.3, v_min_m=0.9, v_max_m=1.1)
RADIUS_M = 0.5  # a cylinder about a vertical axis: depth = R - sqrt(R^2 - u^2)
SPEED_M_S = 0.2


def cylinder_map(tmp_path: Path, felt: RegionConfig = MAP_REGION) -> Path:
    """A touch map of the cylinder, felt at every cell centre of ``felt`` (exact normals)."""
    touch = TouchMap(vertical_plane(), MAP_REGION, cell_m=0.01)
    for u in np.arange(felt.u_min_m + 0.005, felt.u_max_m, 0.01):
        for v in np.arange(felt.v_min_m + 0.005, felt.v_max_m, 0.01):
            root = math.sqrt(RADIUS_M**2 - u**2)
            normal_0 = np.array([root, -u, 0.0]) / RADIUS_M  # world x = n, y = u, z = v
            touch.add(np.array([RADIUS_M - root, u, v]), normal_0, 0.0)
    return touch.save(tmp_path / "touch_map.npz")


def one_pass(u_min_m: float = -0.2, u_max_m: float = 0.2):  # type: ignore[no-untyped-def]
    """A single horizontal pass at v = 1.0 (the pad 0.1 m wide on a 0.1 m high region)."""
    region = RegionConfig(u_min_m=u_min_m, u_max_m=u_max_m, v_min_m=0.95, v_max_m=1.05)
    return plan_raster(region, 0.1, 0.2, "horizontal", SPEED_M_S, 1.0, 20.0)


def test_the_normal_turns_with_the_cylinders_slope_angle(tmp_path: Path) -> None:
    raster = one_pass()
    ahead = surface_ahead(load_learned_surface(cylinder_map(tmp_path)), vertical_plane(), raster)
    assert ahead is not None
    samples = [raster.sample(k * ahead.step_s) for k in range(len(ahead.w_0))]
    u = np.array([sample.uv_m[0] for sample in samples])
    u_dot = np.array([sample.uv_dot_m_s[0] for sample in samples])
    cruise = np.abs(u_dot) > 0.99 * SPEED_M_S  # past the ramps
    # the normal's angle about world z (the cylinder's axis) is -asin(u / R): its rate is
    # -u' / sqrt(R^2 - u^2)
    expected = -u_dot / np.sqrt(RADIUS_M**2 - u**2)
    assert np.allclose(ahead.w_0[cruise, 2], expected[cruise], rtol=0.03)
    assert np.abs(ahead.w_0[cruise, :2]).max() < 1e-6


def test_the_normal_ahead_is_the_cylinders_under_the_reference(tmp_path: Path) -> None:
    raster = one_pass()
    ahead = surface_ahead(load_learned_surface(cylinder_map(tmp_path)), vertical_plane(), raster)
    assert ahead is not None
    u = np.array([raster.sample(k * ahead.step_s).uv_m[0] for k in range(len(ahead.w_0))])
    root = np.sqrt(RADIUS_M**2 - u**2)
    expected = np.column_stack([root, -u, np.zeros_like(u)]) / RADIUS_M
    assert np.abs(ahead.normal_0 - expected).max() < 1e-3


def test_a_lead_reads_the_surface_that_far_ahead_along_the_raster(tmp_path: Path) -> None:
    surface = load_learned_surface(cylinder_map(tmp_path))
    now = surface_ahead(surface, vertical_plane(), one_pass())
    ahead = surface_ahead(surface, vertical_plane(), one_pass(), lead_s=0.03)
    assert now is not None and ahead is not None
    steps = round(0.03 / now.step_s)
    # past the smoothing's start (4 sigma), where the lead's series has no earlier samples
    assert np.abs(ahead.normal_0[:-steps][30:] - now.normal_0[steps:][30:]).max() < 1e-9


def test_a_raster_off_the_map_gets_no_motion(tmp_path: Path) -> None:
    felt = RegionConfig(u_min_m=-0.3, u_max_m=0.3, v_min_m=0.9, v_max_m=0.92)
    surface = load_learned_surface(cylinder_map(tmp_path, felt))
    assert surface_ahead(surface, vertical_plane(), one_pass()) is None  # 8 cm from a felt cell


def test_the_weight_fades_where_the_map_ends(tmp_path: Path) -> None:
    felt = RegionConfig(u_min_m=0.0, u_max_m=0.3, v_min_m=0.9, v_max_m=1.1)
    surface = load_learned_surface(cylinder_map(tmp_path, felt))
    ahead = surface_ahead(surface, vertical_plane(), one_pass())
    assert ahead is not None
    assert ahead.weight.max() == pytest.approx(1.0) and ahead.weight.min() == pytest.approx(0.0)
    assert np.all(np.abs(np.diff(ahead.weight)) < 0.05)  # no step: smoothed over 15 ms


def test_a_file_that_is_no_touch_map_names_the_key(tmp_path: Path) -> None:
    path = tmp_path / "other.npz"
    np.savez(path, depth=np.zeros(3))
    with pytest.raises(ConfigError, match=r"prior\.touch_map"):
        load_learned_surface(path)


def learned_push(
    tilt_deg: float, weight: float = 1.0, controller: HybridController | None = None
) -> np.ndarray:
    """The law's feed-forward about tool x and y for a surface with no motion whose normal is
    ``tilt_deg`` off the tool axis about tool x."""
    controller = controller or HybridController(
        ControlConfig(), ToolModel.from_config(ToolConfig()), np.ones(6), np.zeros(6), 0.001
    )
    angle = math.radians(tilt_deg)
    normal_0 = np.array([0.0, -math.sin(angle), math.cos(angle)])  # R_0S = I: tool = world
    zero = np.zeros(3)
    motion = SurfaceMotion(zero, zero, normal_0, weight)
    return controller._moment_feedforward(motion, np.eye(3))


def test_the_tool_is_turned_towards_a_learned_normal_near_its_axis() -> None:
    push = learned_push(1.0)  # N = Rx(1 deg) z: a positive turn about tool x brings z to N
    expected = ControlConfig().learned_normal_kp * math.sin(math.radians(1.0)) * 0.8
    assert push.shape == (2,)  # about tool x and y: it never reaches the motion or force axes
    assert push[0] == pytest.approx(expected) and push[1] == 0.0


def test_the_feedforward_scales_once_with_the_maps_weight() -> None:
    assert learned_push(1.0, weight=0.5)[0] == pytest.approx(0.5 * learned_push(1.0)[0])


def disagreeing_controller() -> HybridController:
    """A controller fed 1 s of a map 4.5 deg off the tool axis (within the instant's 5 deg)."""
    controller = HybridController(
        ControlConfig(), ToolModel.from_config(ToolConfig()), np.ones(6), np.zeros(6), 0.001
    )
    for _ in range(1000):
        learned_push(4.5, controller=controller)
    return controller


def test_a_map_that_kept_disagreeing_with_the_pad_is_no_longer_followed() -> None:
    controller = disagreeing_controller()  # its running disagreement is over 4 deg
    assert learned_push(1.0, controller=controller)[0] == 0.0


def test_a_new_contact_trusts_the_map_afresh() -> None:
    controller = disagreeing_controller()
    controller.reset_integrators()  # as at each change of law: a patch's contact
    assert learned_push(1.0, controller=controller)[0] == pytest.approx(learned_push(1.0)[0])


def test_a_learned_normal_far_from_the_tool_axis_is_not_trusted() -> None:
    assert np.abs(learned_push(5.01)).max() == 0.0 and np.abs(learned_push(20.0)).max() == 0.0
