"""The soil map: removal under the pad, its figures, its images and its texture on the surface."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cabclean.config import RegionConfig, SoilConfig, SurfaceConfig
from cabclean.metrics.image import ink_index
from cabclean.prior import vertical_plane
from cabclean.sim.soil import (
    INK_RGB,
    PAINT_RGB,
    SoilMap,
    add_soil_texture,
    update_soil_texture,
)
from cabclean.sim.surfaces import R_0H, add_surface, build_surface

CELL_M = 0.005
SOIL = SoilConfig(cell_m=CELL_M, pressure_threshold_pa=300.0, removal_per_pa_m=1.5e-5)
REGION = RegionConfig(u_min_m=0.0, u_max_m=0.6, v_min_m=1.0, v_max_m=1.4)  # 120 x 80 cells
PAD_CELLS = 5
PAD_CELL_M = 0.02


def pad_cells_uv_m(center_u_m: float, center_v_m: float) -> np.ndarray:
    """Centres (25, 2) of a 5 x 5 pad of 20 mm cells."""
    offsets = (np.arange(PAD_CELLS) - (PAD_CELLS - 1) / 2) * PAD_CELL_M
    u, v = np.meshgrid(center_u_m + offsets, center_v_m + offsets)
    return np.stack([u.ravel(), v.ravel()], axis=-1)


def stroke(soil: SoilMap, u_from_m: float, u_to_m: float, v_m: float, pressure_pa: float) -> None:
    """Sweep the pad along u in 1 mm steps, every cell pressing ``pressure_pa``."""
    n_cells = PAD_CELLS**2
    for u in np.arange(u_from_m, u_to_m + 1e-9, 0.001):
        soil.apply_pad(
            pad_cells_uv_m(u, v_m),
            np.full(n_cells, pressure_pa),
            np.full(n_cells, 0.001),
            PAD_CELL_M,
        )


def single_square(soil: SoilMap, u_m: float, v_m: float, side_m: float, removal: float) -> None:
    """One pad cell, pressing above the threshold, taking ``removal`` off every cell under it."""
    excess_pa = 700.0
    pressure_pa = SOIL.pressure_threshold_pa + excess_pa
    soil.apply_pad(
        [[u_m, v_m]], [pressure_pa], [removal / (SOIL.removal_per_pa_m * excess_pa)], side_m
    )


def test_a_new_map_is_full_of_soil() -> None:
    soil = SoilMap(REGION, SOIL)
    assert soil.remaining.shape == (80, 120)
    assert np.all(soil.remaining == 1.0) and not soil.wiped.any()
    assert soil.initial_total == 80 * 120
    assert soil.covered_fraction == 0.0 and soil.removed_fraction == 0.0


def test_a_region_of_whole_cells_has_the_grid_on_its_lower_corner() -> None:
    soil = SoilMap(REGION, SOIL)
    assert (soil.u0_m, soil.v0_m) == (REGION.u_min_m, REGION.v_min_m)


def test_a_region_of_no_whole_number_of_cells_hangs_its_rows_from_its_top() -> None:
    # 0.3972 m high is 79.44 cells: the 79 rows whose centres lie in it (an 80th would centre
    # 0.3 mm under the bottom edge), the top row ending on the top (where the pads reach).
    region = REGION.model_copy(update={"v_min_m": 1.0028})
    soil = SoilMap(region, SOIL)
    rows = soil.remaining.shape[0]
    assert rows == 79
    assert soil.v0_m + rows * CELL_M == pytest.approx(region.v_max_m, abs=1e-12)
    assert soil.v0_m == pytest.approx(1.0050, abs=1e-12)


def test_a_bottom_row_with_its_centre_in_the_region_is_judged() -> None:
    # 0.3978 m is 79.56 cells: 80 rows, the bottom one's centre 0.3 mm above the bottom edge.
    region = REGION.model_copy(update={"v_min_m": 1.0022})
    soil = SoilMap(region, SOIL)
    assert soil.remaining.shape[0] == 80
    assert soil.v0_m + 0.5 * CELL_M == pytest.approx(1.0025, abs=1e-12)


def test_straight_stroke_wipes_exactly_the_cells_under_it() -> None:
    soil = SoilMap(REGION, SOIL)
    # Pad edges 0.1 mm past cell boundaries: the pad (100 mm) spans v 1.1001..1.2001, the sweep
    # u 0.1001..0.4001, so it covers centres of rows 20..39 (100 mm / 5 mm = 20 rows) and
    # columns 20..79 (300 mm / 5 mm = 60 columns).
    stroke(soil, u_from_m=0.1501, u_to_m=0.3501, v_m=1.1501, pressure_pa=2000.0)
    expected = np.zeros((80, 120), dtype=bool)
    expected[20:40, 20:80] = True
    np.testing.assert_array_equal(soil.wiped, expected)
    assert np.all(soil.remaining[~expected] == 1.0) and np.all(soil.remaining[expected] < 1.0)


def test_pressure_at_or_below_the_threshold_removes_nothing() -> None:
    soil = SoilMap(REGION, SOIL)
    stroke(soil, u_from_m=0.15, u_to_m=0.35, v_m=1.2, pressure_pa=SOIL.pressure_threshold_pa)
    assert not soil.wiped.any() and np.all(soil.remaining == 1.0)


def test_only_pad_cells_above_the_threshold_wipe() -> None:
    soil = SoilMap(REGION, SOIL)
    cells = np.array([[0.1001 + 0.01, 1.1001 + 0.01], [0.3001 + 0.01, 1.1001 + 0.01]])
    soil.apply_pad(cells, [1000.0, 100.0], [0.01, 0.01], 0.02)
    assert soil.wiped[20:24, 20:24].all() and soil.wiped.sum() == 16


@pytest.mark.parametrize(
    "pressure_pa, slide_m", [(1000.0, 0.001), (2000.0, 0.001), (1000.0, 0.003)]
)
def test_removal_is_preston_on_the_pressure_above_adhesion(
    pressure_pa: float, slide_m: float
) -> None:
    soil = SoilMap(REGION, SOIL)
    soil.apply_pad([[0.3001 + 0.01, 1.2001 + 0.01]], [pressure_pa], [slide_m], 0.02)
    removed = 1.0 - soil.remaining[soil.wiped]
    excess_pa = pressure_pa - 300.0  # SOIL's adhesion pressure
    np.testing.assert_allclose(removed, 1.5e-5 * excess_pa * slide_m, rtol=1e-9)


def test_one_stroke_takes_off_the_dose_of_five_cells_sliding_past() -> None:
    # By hand: the 5 x 5 pad of 20 mm cells slides 0.3 m along +u at 2000 Pa, 1 mm a step, its
    # trailing edge starting at u = 0.1001 m. A soil cell the whole pad passes over lies under
    # each of the 5 cells of its row for 20 steps, so it is slid over for 100 mm at 1700 Pa
    # above adhesion and loses 1.5e-5 x 1700 x 0.1 = 0.00255 of its layer. Column 21, centred
    # at u = 0.1075 m, starts under the trailing cell [0.1001, 0.1201) and stays under it for
    # the 8 steps at travel 0..7 mm, 8 mm of slide; no other cell ever reaches it.
    soil = SoilMap(REGION, SOIL)
    stroke(soil, u_from_m=0.1501, u_to_m=0.4501, v_m=1.1501, pressure_pa=2000.0)
    per_m = 1.5e-5 * 1700.0
    np.testing.assert_allclose(soil.remaining[20:40, 60:80], 1.0 - per_m * 0.1, rtol=1e-9)
    np.testing.assert_allclose(soil.remaining[20:40, 21], 1.0 - per_m * 0.008, rtol=1e-9)


def test_removal_adds_up_over_steps() -> None:
    soil = SoilMap(REGION, SOIL)
    for _ in range(3):
        single_square(soil, 0.3001 + 0.01, 1.2001 + 0.01, 0.02, removal=0.1)
    np.testing.assert_allclose(soil.remaining[soil.wiped], 0.7, rtol=1e-9)


def test_overlapping_pad_cells_both_remove() -> None:
    soil = SoilMap(REGION, SOIL)
    center = [0.3001 + 0.01, 1.2001 + 0.01]
    soil.apply_pad([center, center], [1000.0, 1000.0], [0.01, 0.01], 0.02)
    np.testing.assert_allclose(soil.remaining[soil.wiped], 1.0 - 2 * 1.5e-5 * 700.0 * 0.01)


def test_remaining_soil_never_goes_below_zero() -> None:
    soil = SoilMap(REGION, SOIL)
    for removal in (0.7, 0.7, 5.0):
        single_square(soil, 0.3001 + 0.01, 1.2001 + 0.01, 0.02, removal)
    assert soil.remaining.min() == 0.0
    assert soil.removed_fraction == pytest.approx(16 / (80 * 120))


def test_pad_hanging_off_the_region_wipes_only_the_region() -> None:
    soil = SoilMap(REGION, SOIL)
    single_square(soil, REGION.u_min_m, REGION.v_min_m, 0.04, removal=1.0)  # a quarter on it
    assert soil.wiped[:4, :4].all() and soil.wiped.sum() == 16


def test_pad_far_from_the_region_changes_nothing() -> None:
    soil = SoilMap(REGION, SOIL)
    single_square(soil, -3.0, 5.0, 0.04, removal=1.0)
    assert not soil.wiped.any() and soil.removed_fraction == 0.0


def test_covered_and_removed_fractions_of_a_known_stroke() -> None:
    region = RegionConfig(u_min_m=0.0, u_max_m=0.1, v_min_m=1.0, v_max_m=1.1)  # 20 x 20 cells
    soil = SoilMap(region, SOIL)
    single_square(soil, 0.0251, 1.0251, 0.05, removal=0.6)  # 10 x 10 cells down to 0.4
    assert soil.covered_fraction == pytest.approx(100 / 400)
    assert soil.removed_fraction == pytest.approx(0.6 * 100 / 400)
    single_square(soil, 0.0751, 1.0251, 0.05, removal=0.3)  # 10 x 10 more, down to 0.7
    assert soil.covered_fraction == pytest.approx(100 / 400)
    assert soil.removed_fraction == pytest.approx((0.6 + 0.3) * 100 / 400)


def test_save_writes_the_map_and_its_figures(tmp_path: Path) -> None:
    soil = SoilMap(REGION, SOIL)
    single_square(soil, 0.3001 + 0.01, 1.2001 + 0.01, 0.02, removal=0.8)
    soil.save(tmp_path / "soil.npz")
    saved = np.load(tmp_path / "soil.npz")
    np.testing.assert_array_equal(saved["remaining"], soil.remaining)
    np.testing.assert_array_equal(saved["wiped"], soil.wiped)
    assert (float(saved["cell_m"]), float(saved["u0_m"]), float(saved["v0_m"])) == (
        CELL_M,
        0.0,
        1.0,
    )
    assert float(saved["covered_fraction"]) == soil.covered_fraction
    assert float(saved["removed_fraction"]) == soil.removed_fraction


def test_texture_shows_ink_on_soil_and_paint_where_clean() -> None:
    soil = SoilMap(REGION, SOIL)
    single_square(soil, REGION.u_max_m - 0.05, REGION.v_max_m - 0.05, 0.1, removal=1.0)
    image = soil.texture_rgb(120, 80)
    assert image.shape == (80, 120, 3) and image.dtype == np.uint8
    # As seen from the robot: the (u_max, v_max) corner is the top left.
    np.testing.assert_array_equal(image[:20, :20], np.broadcast_to(PAINT_RGB, (20, 20, 3)))
    np.testing.assert_array_equal(image[20:, :], np.broadcast_to(INK_RGB, (60, 120, 3)))
    np.testing.assert_array_equal(image[:, 20:], np.broadcast_to(INK_RGB, (80, 100, 3)))


@pytest.mark.parametrize("left", [0.25, 0.5, 0.75])
def test_texture_ink_index_equals_the_soil_left(left: float) -> None:
    soil = SoilMap(REGION, SOIL)
    single_square(soil, 0.3, 1.2, 1.0, removal=1.0 - left)
    pixel = soil.texture_rgb(12, 8)[4, 6]
    assert abs(float(ink_index(pixel)) - left) < 0.01  # within the rounding to 8-bit colour


def test_texture_is_pure_ink_when_full_and_pure_paint_when_clean() -> None:
    full = SoilMap(REGION, SOIL)
    np.testing.assert_array_equal(full.texture_rgb(12, 8)[4, 6], INK_RGB)
    clean = SoilMap(REGION, SOIL)
    single_square(clean, 0.3, 1.2, 1.0, removal=1.0)
    np.testing.assert_array_equal(clean.texture_rgb(12, 8)[4, 6], PAINT_RGB)


def test_cleared_copy_is_all_paint_and_leaves_the_map_as_it_was() -> None:
    soil = SoilMap(REGION, SOIL)
    single_square(soil, 0.3, 1.2, 0.1, removal=0.4)
    remaining = soil.remaining.copy()
    clean = soil.cleared()
    np.testing.assert_array_equal(clean.texture_rgb(12, 8), np.broadcast_to(PAINT_RGB, (8, 12, 3)))
    np.testing.assert_array_equal(soil.remaining, remaining)


def test_rendered_surface_shows_the_soil_where_the_map_has_it() -> None:
    plane = vertical_plane()
    surface = build_surface(SurfaceConfig(kind="plane"), plane)
    region = RegionConfig()  # u 0.32..0.92, v 0.90..1.30 on the patch around (0.62, 1.10)
    soil = SoilMap(region, SOIL)
    spec = mujoco.MjSpec()
    texture = add_soil_texture(spec, surface, soil, texel_m=CELL_M)
    add_surface(
        spec, surface, 0.005, friction=0.35, time_constant_s=0.004, material=texture.material
    )
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R_0H(plane).ravel())  # the camera looks along +n, u to its left
    spec.worldbody.add_camera(
        name="front",
        pos=plane.to_world(0.62, 1.10, -1.0),
        quat=quat,
        proj=mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC,
        fovy=0.6,  # metres of height in view: 0.005 m per pixel at 120 px
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    try:
        renderer = mujoco.Renderer(model, 120, 160)
    except mujoco.FatalError as exc:
        pytest.skip(f"no offscreen OpenGL (run with MUJOCO_GL=egl): {exc}")

    def is_ink(pixel: np.ndarray) -> bool:
        return int(pixel[2]) - int(pixel[0]) > 60

    def pixel_of(image: np.ndarray, u_m: float, v_m: float) -> np.ndarray:
        return image[int(60 - (v_m - 1.10) / 0.005), int(80 - (u_m - 0.62) / 0.005)]

    with renderer:
        # Clean the region at its (u_max, v_max) corner, then upload the texture.
        single_square(soil, 0.92, 1.30, 0.6, removal=1.0)
        tex_id = update_soil_texture(model, texture, soil)
        renderer._gl_context.make_current()
        mujoco.mjr_uploadTexture(model, renderer._mjr_context, tex_id)
        renderer.update_scene(data, camera="front")
        image = renderer.render()

    assert not is_ink(pixel_of(image, 0.85, 1.25))  # cleaned: paint
    assert is_ink(pixel_of(image, 0.40, 1.25))  # +u side of the region still soiled
    assert is_ink(pixel_of(image, 0.85, 0.95))  # low side of the region still soiled
    assert not is_ink(pixel_of(image, 0.26, 1.10))  # off the region: paint
