"""Area covered from before/after images (Sec. 4), on synthetic pictures of known coverage."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from cabclean.config import RegionConfig, SoilConfig
from cabclean.metrics import image_covered_fraction, ink_index, load_images, mask_from_image
from cabclean.metrics.image import INK_RGB, PAINT_RGB
from cabclean.sim.soil import SoilMap

HEIGHT, WIDTH = 240, 320
REGION = (slice(40, 200), slice(60, 260))  # 160 x 200 pixels, inked before
CLEANED = (slice(60, 180), slice(80, 230))  # 120 x 150 pixels, painted clean after
CLEANED_FRACTION = (120 * 150) / (160 * 200)
STRIP = (slice(40, 200), slice(60, 80))  # the region's 20 leftmost of 200 columns
STRIP_FRACTION = 20 / 200
BACKGROUND_RGB = (12, 12, 16)


def scene(cleaned: tuple[slice, slice] | None) -> np.ndarray:
    """Dark background, a band of paint, the inked region with an optional cleaned patch."""
    image = np.empty((HEIGHT, WIDTH, 3), dtype=np.uint8)
    image[:] = BACKGROUND_RGB
    image[20:220, 20:300] = PAINT_RGB
    image[REGION] = INK_RGB
    if cleaned is not None:
        image[cleaned] = PAINT_RGB
    return image


def region_mask() -> np.ndarray:
    mask = np.zeros((HEIGHT, WIDTH), dtype=bool)
    mask[REGION] = True
    return mask


def relit(image: np.ndarray, gain: float, noise_std: float, seed: int) -> np.ndarray:
    """The same picture under another exposure, with sensor noise."""
    rng = np.random.default_rng(seed)
    noisy = image * gain + rng.normal(0.0, noise_std, image.shape)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def ink_left_rgb(left: float) -> tuple[int, int, int]:
    """A colour whose chromaticity lies ``left`` of the way from the paint's to the ink's.

    That is how much ink a pixel shows, brightness aside: the simulator paints soil this way.
    """
    ink = np.asarray(INK_RGB, float) + 1.0  # chromaticity adds one count per channel
    paint = np.asarray(PAINT_RGB, float) + 1.0
    chroma = left * ink / ink.sum() + (1.0 - left) * paint / paint.sum()
    red, green, blue = np.rint(chroma * ink.sum() - 1.0).astype(int)  # as bright as the ink
    return int(red), int(green), int(blue)


def half_worn(strip_cleaned: bool) -> np.ndarray:
    """The region with 55 % of its ink left everywhere, and its left strip clean if asked."""
    image = scene(None)
    image[REGION] = ink_left_rgb(0.55)
    if strip_cleaned:
        image[STRIP] = PAINT_RGB
    return image


def test_a_painted_clean_rectangle_gives_its_area_fraction() -> None:
    fraction = image_covered_fraction(
        scene(None), scene(CLEANED), region_mask(), clean_rgb=PAINT_RGB
    )
    assert fraction == pytest.approx(CLEANED_FRACTION, abs=1e-12)


@pytest.mark.parametrize(("gain_before", "gain_after"), [(1.0, 0.6), (0.7, 1.15), (0.45, 0.9)])
def test_coverage_survives_a_change_of_lighting_and_noise(
    gain_before: float, gain_after: float
) -> None:
    before = relit(scene(None), gain_before, noise_std=6.0, seed=1)
    after = relit(scene(CLEANED), gain_after, noise_std=6.0, seed=2)
    fraction = image_covered_fraction(before, after, region_mask(), clean_rgb=PAINT_RGB)
    assert fraction == pytest.approx(CLEANED_FRACTION, abs=0.005)


def test_only_pixels_inked_before_count() -> None:
    before = scene(None)
    before[40:80, 60:260] = PAINT_RGB  # the upper quarter of the region was never inked
    after = scene(None)
    after[40:200, 60:160] = PAINT_RGB  # the left half is clean after
    fraction = image_covered_fraction(before, after, region_mask(), clean_rgb=PAINT_RGB)
    assert fraction == pytest.approx(0.5)


def test_an_uncleaned_region_gives_zero() -> None:
    before = relit(scene(None), 1.0, noise_std=6.0, seed=3)
    after = relit(scene(None), 0.8, noise_std=6.0, seed=4)
    assert image_covered_fraction(before, after, region_mask(), clean_rgb=PAINT_RGB) == 0.0


def test_a_fully_cleaned_region_gives_one() -> None:
    before = relit(scene(None), 1.0, noise_std=6.0, seed=3)
    after = relit(scene(REGION), 0.8, noise_std=6.0, seed=5)
    assert image_covered_fraction(before, after, region_mask(), clean_rgb=PAINT_RGB) == 1.0


def test_ink_half_worn_everywhere_counts_only_the_strip_cleaned_to_paint() -> None:
    fraction = image_covered_fraction(
        scene(None), half_worn(strip_cleaned=True), region_mask(), clean_rgb=PAINT_RGB
    )
    assert fraction == pytest.approx(STRIP_FRACTION, abs=1e-12)


def test_a_clean_image_of_the_panel_sets_the_clean_level() -> None:
    tinted_paint_rgb = ink_left_rgb(0.6)  # a bluish paint: ink index 0.6, so the cut is at 0.8
    after, clean = scene(None), scene(None)
    after[CLEANED] = tinted_paint_rgb
    clean[REGION] = tinted_paint_rgb
    fraction = image_covered_fraction(scene(None), after, region_mask(), clean_rgb=clean)
    assert fraction == pytest.approx(CLEANED_FRACTION, abs=1e-12)


def test_a_given_threshold_replaces_the_clean_reference() -> None:
    after = half_worn(strip_cleaned=True)  # ink index 0.55 off the strip, 0 on it
    fraction = image_covered_fraction(scene(None), after, region_mask(), threshold=0.6)
    assert fraction == pytest.approx(1.0)


def test_no_clean_reference_and_no_threshold_raise() -> None:
    with pytest.raises(ValueError, match="no clean reference"):
        image_covered_fraction(scene(None), scene(CLEANED), region_mask())


def test_other_ink_colours_are_scored_with_their_reference_colour() -> None:
    red_rgb = (150, 25, 20)
    before, after = scene(None), scene(CLEANED)
    before[REGION] = red_rgb
    after[REGION] = red_rgb
    after[CLEANED] = PAINT_RGB
    fraction = image_covered_fraction(
        before, after, region_mask(), clean_rgb=PAINT_RGB, ink_rgb=red_rgb
    )
    assert fraction == pytest.approx(CLEANED_FRACTION)


def test_no_ink_before_gives_nan_and_mismatched_sizes_raise() -> None:
    clean = scene(REGION)
    assert np.isnan(image_covered_fraction(clean, clean, region_mask(), clean_rgb=clean))
    with pytest.raises(ValueError, match="differ in size"):
        image_covered_fraction(clean, clean[:-1], region_mask(), clean_rgb=PAINT_RGB)


def test_ink_index_is_zero_on_paint_one_on_ink_and_ignores_brightness() -> None:
    colours = np.array([PAINT_RGB, INK_RGB], dtype=float)
    assert ink_index(colours) == pytest.approx([0.0, 1.0], abs=0.02)
    assert ink_index(colours * 0.5) == pytest.approx(ink_index(colours), abs=0.02)


def test_mask_and_images_load_from_a_run_folder(tmp_path: Path) -> None:
    mask_rgb = np.zeros((HEIGHT, WIDTH, 3), dtype=np.uint8)
    mask_rgb[REGION] = 255
    assert np.array_equal(mask_from_image(mask_rgb), region_mask())
    assert load_images(tmp_path) is None
    iio.imwrite(tmp_path / "before.png", scene(None))
    iio.imwrite(tmp_path / "after.png", scene(CLEANED))
    iio.imwrite(tmp_path / "region_mask.png", mask_rgb)
    images = load_images(tmp_path)
    assert images is not None and images.clean_rgb is None
    iio.imwrite(tmp_path / "clean.png", scene(REGION))
    images = load_images(tmp_path)
    assert images is not None and images.clean_rgb is not None
    fraction = image_covered_fraction(
        images.before_rgb, images.after_rgb, images.mask, clean_rgb=images.clean_rgb
    )
    assert fraction == pytest.approx(CLEANED_FRACTION)


def test_in_a_run_folder_the_image_figure_is_the_soil_grids(tmp_path: Path) -> None:
    """Columns of cells with 45 % (3), 55 % (2), 0 % (1) and all (4) soil left: 4 in 10 covered."""
    cell_m = 0.005
    soil = SoilMap(
        RegionConfig(u_min_m=0.0, u_max_m=0.05, v_min_m=1.0, v_max_m=1.04),  # 10 x 8 cells
        SoilConfig(cell_m=cell_m, pressure_threshold_pa=300.0, removal_per_pa_m=1e-3),
    )
    before = soil.texture_rgb(100, 80)
    for column, removed in enumerate([0.55] * 3 + [0.45] * 2 + [1.0]):
        centres_uv_m = [((column + 0.5) * cell_m, 1.0 + (row + 0.5) * cell_m) for row in range(8)]
        slide_m = removed / (1e-3 * (1000.0 - 300.0))  # at 1000 Pa, 700 Pa above adhesion
        soil.apply_pad(centres_uv_m, np.full(8, 1000.0), np.full(8, slide_m), cell_m)
    iio.imwrite(tmp_path / "before.png", before)
    iio.imwrite(tmp_path / "after.png", soil.texture_rgb(100, 80))
    iio.imwrite(tmp_path / "clean.png", soil.cleared().texture_rgb(100, 80))
    iio.imwrite(tmp_path / "region_mask.png", np.full((80, 100), 255, dtype=np.uint8))
    images = load_images(tmp_path)
    assert images is not None
    fraction = image_covered_fraction(
        images.before_rgb, images.after_rgb, images.mask, clean_rgb=images.clean_rgb
    )
    assert soil.covered_fraction == pytest.approx(0.4)
    assert fraction == pytest.approx(0.4)
