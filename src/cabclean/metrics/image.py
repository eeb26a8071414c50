"""Area covered, judged from photographs before and after cleaning (Sec. 4, third criterion).

"This criteria consists in marking a region of the surface with ink and executing the automatic
cleaning process. By analysing an image before and after the cleaning process, it is possible to
verify how much of the region was covered." Each pixel gets an ink index: where its chromaticity
(brightness divided out, so exposure does not matter) lies on the line from paint (0) to ink (1).
A pixel inked before counts as cleaned once its index after has fallen below a threshold that
does not come from the after image: ``CLEANED_AT`` (half) of the way from the clean level to the
ink as laid (the median over the mask of the before image), as the soil grid counts a cell
covered with less than half its soil left. The clean level comes from a clean reference: the
colour of clean paint, or an image of the same panel clean. A threshold may be given instead.

Scoring real photographs: take the pictures from the same camera pose (a tripod, or register them
first) with the arm out of view; draw a mask image of the same size, white over the inked target
region (mostly ink in the before picture), black elsewhere; then call
``image_covered_fraction(before, after, mask, clean_rgb=clean)`` with ``clean`` a photograph of the
panel clean or a typical clean-paint pixel, or pass ``threshold`` (an ink index) instead. Set
``ink_rgb`` and ``paint_rgb`` to a typical pixel of each when the ink is not dark blue on light
grey.

What the simulator's images prove: there the before, after and clean images are renders of the
soil grid, so their agreement with the grid checks the image pipeline (camera, mask, texture
orientation, threshold), not the coverage itself. The images are the path for real photographs.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import imageio.v3 as iio
import numpy as np

from cabclean.run_files import AFTER_FILE, BEFORE_FILE, CLEAN_FILE, MASK_FILE

INK_RGB: tuple[int, int, int] = (20, 30, 120)  # the simulator's dark blue ink
PAINT_RGB: tuple[int, int, int] = (215, 215, 210)  # the simulator's light grey paint
CLEANED_AT = 0.5  # cleaned below this share of the way from the clean level to the ink as laid
MIN_CONTRAST = 0.2  # ink index (reference ink - paint = 1): less between ink and clean is no ink


class ImagePair(NamedTuple):
    """Before and after images (H, W, 3), the region's mask (H, W) bool, a clean reference."""

    before_rgb: np.ndarray
    after_rgb: np.ndarray
    mask: np.ndarray
    clean_rgb: np.ndarray | None = None  # the same panel clean (H, W, 3), or one colour (3,)


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    """Colour with brightness divided out: (r, g, b) / (r + g + b), shape (..., 3).

    One count is added to each channel so black pixels come out neutral grey, not undefined.
    """
    colour = np.asarray(rgb, dtype=float)[..., :3] + 1.0
    return colour / np.sum(colour, axis=-1, keepdims=True)


def ink_index(
    rgb: np.ndarray,
    ink_rgb: tuple[int, int, int] = INK_RGB,
    paint_rgb: tuple[int, int, int] = PAINT_RGB,
) -> np.ndarray:
    """Position of each pixel's chromaticity on the line from paint (0) to ink (1), shape (...).

    Scaling a pixel's brightness leaves its index unchanged.
    """
    paint = chromaticity(np.array(paint_rgb))
    axis = chromaticity(np.array(ink_rgb)) - paint
    return (chromaticity(rgb) - paint) @ axis / float(axis @ axis)


def ink_threshold(ink_level: float, clean_level: float, cleaned_at: float = CLEANED_AT) -> float:
    """The ink index below which a pixel counts as cleaned: ``cleaned_at`` of the way up."""
    return clean_level + cleaned_at * (ink_level - clean_level)


def _check_size(mask: np.ndarray, **images: np.ndarray) -> None:
    """Raise ValueError unless every image is as high and wide as the mask."""
    if any(image.shape[:2] != mask.shape for image in images.values()):
        sizes = ", ".join(f"{name} {image.shape[:2]}" for name, image in images.items())
        raise ValueError(f"images and mask differ in size: {sizes}, mask {mask.shape}")


def clean_level(
    clean_rgb: np.ndarray,
    mask: np.ndarray,
    ink_rgb: tuple[int, int, int] = INK_RGB,
    paint_rgb: tuple[int, int, int] = PAINT_RGB,
) -> float:
    """Ink index of clean paint: of one colour (3,), or the median over the mask of an image."""
    clean_rgb, mask = np.asarray(clean_rgb), np.asarray(mask, dtype=bool)
    if clean_rgb.ndim == 1:
        return float(ink_index(clean_rgb, ink_rgb, paint_rgb))
    _check_size(mask, clean=clean_rgb)
    return float(np.median(ink_index(clean_rgb[mask], ink_rgb, paint_rgb)))


def image_covered_fraction(
    before_rgb: np.ndarray,
    after_rgb: np.ndarray,
    mask: np.ndarray,
    *,
    clean_rgb: np.ndarray | tuple[int, int, int] | None = None,
    threshold: float | None = None,
    ink_rgb: tuple[int, int, int] = INK_RGB,
    paint_rgb: tuple[int, int, int] = PAINT_RGB,
) -> float:
    """Among the mask pixels that are ink before, the share that are no longer ink after (Sec. 4).

    ``before_rgb`` and ``after_rgb`` have shape (H, W, 3) (an alpha channel is ignored), ``mask``
    shape (H, W), true over the target region. Ink is an ``ink_index`` above ``threshold``; when
    it is None, ``ink_threshold`` sets it from the median index of the masked before pixels and
    the ``clean_level`` of ``clean_rgb`` (a clean image of the panel, or one clean colour).
    Raises ValueError when neither is given. NaN when no masked pixel is ink before, or the
    before image's ink level lies within ``MIN_CONTRAST`` of the clean level.
    """
    mask = np.asarray(mask, dtype=bool)
    _check_size(mask, before=before_rgb, after=after_rgb)
    if threshold is None and clean_rgb is None:
        raise ValueError(
            "no clean reference: give clean_rgb (a clean image of the panel or a clean-paint "
            "colour) or threshold (an ink index) to tell cleaned pixels from ink"
        )
    before = ink_index(before_rgb[mask], ink_rgb, paint_rgb)
    after = ink_index(after_rgb[mask], ink_rgb, paint_rgb)
    if before.size == 0:
        return float("nan")
    if threshold is None:
        ink_level = float(np.median(before))
        clean_index = clean_level(np.asarray(clean_rgb), mask, ink_rgb, paint_rgb)
        if ink_level - clean_index < MIN_CONTRAST:
            return float("nan")
        threshold = ink_threshold(ink_level, clean_index)
    inked_before = before > threshold
    if not inked_before.any():
        return float("nan")
    return float(np.mean(after[inked_before] < threshold))


def mask_from_image(image: np.ndarray) -> np.ndarray:
    """Bool mask from a mask image (grey, RGB or RGBA): true where it is brighter than mid-grey."""
    image = np.asarray(image)
    if image.dtype == bool:
        return image
    full_scale = float(np.iinfo(image.dtype).max) if image.dtype.kind in "ui" else 1.0
    grey = image[..., :3].mean(axis=-1) if image.ndim == 3 else image
    return grey > 0.5 * full_scale


def load_images(run_dir: Path) -> ImagePair | None:
    """A run folder's before, after and mask images, and its clean reference if there is one.

    None if the before, after or mask image is absent.
    """
    paths = [Path(run_dir) / name for name in (BEFORE_FILE, AFTER_FILE, MASK_FILE)]
    if not all(path.is_file() for path in paths):
        return None
    before, after, mask = (iio.imread(path) for path in paths)
    clean_path = Path(run_dir) / CLEAN_FILE
    clean = iio.imread(clean_path)[..., :3] if clean_path.is_file() else None
    return ImagePair(before[..., :3], after[..., :3], mask_from_image(mask), clean)
