"""Images of the trial: the inked region before and after (the paper's ink test), and the
video's follow camera (``follow_view``; ``sim.video`` renders the frames).

A clean reference image, the same view with all soil gone, sets the judge's ink threshold.

The front camera is orthographic and looks along the plane normal, and only geom group 0 (the
surface) is drawn, so the arm never hides the ink and a pixel maps linearly to plane coordinates.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import imageio.v3 as iio
import mujoco
import numpy as np

from cabclean.run_files import AFTER_FILE, BEFORE_FILE, CLEAN_FILE, MASK_FILE
from cabclean.sim.scene import FRONT_CAMERA, Cell
from cabclean.sim.soil import SoilMap, SoilTexture, update_soil_texture

IMAGE_WIDTH_PX = 640
IMAGE_HEIGHT_PX = 480


class ImageRecorder:
    """Renders before/after images and the region's mask from the front camera."""

    def __init__(self, cell: Cell, texture: SoilTexture) -> None:
        self.cell = cell
        self.texture = texture
        self.renderer = mujoco.Renderer(cell.model, IMAGE_HEIGHT_PX, IMAGE_WIDTH_PX)
        self.surface_only = mujoco.MjvOption()
        self.surface_only.geomgroup[:] = 0
        self.surface_only.geomgroup[0] = 1

    def close(self) -> None:
        self.renderer.close()

    def _paint(self, soil: SoilMap) -> None:
        tex_id = update_soil_texture(self.cell.model, self.texture, soil)
        mujoco.mjr_uploadTexture(self.cell.model, self.renderer._mjr_context, tex_id)

    def surface_image(self, data: mujoco.MjData, soil: SoilMap) -> np.ndarray:
        """The surface as the front camera sees it, soil painted as it is now."""
        self._paint(soil)
        self.renderer.update_scene(data, camera=FRONT_CAMERA, scene_option=self.surface_only)
        return self.renderer.render().copy()

    def region_mask(self) -> np.ndarray:
        """Pixels of the front image inside the target region (bool, H x W)."""
        model = self.cell.model
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, FRONT_CAMERA)
        metres_per_px = model.cam_fovy[cam] / IMAGE_HEIGHT_PX
        u_c, v_c, _ = self.cell.surface.plane.to_plane(model.cam_pos[cam])
        cols = np.arange(IMAGE_WIDTH_PX) + 0.5 - 0.5 * IMAGE_WIDTH_PX
        rows = np.arange(IMAGE_HEIGHT_PX) + 0.5 - 0.5 * IMAGE_HEIGHT_PX
        u = u_c - cols * metres_per_px  # image right is -u: the camera faces the cab
        v = v_c - rows * metres_per_px
        r = self.cell.soil_region
        inside_u = (u >= r.u_min_m) & (u <= r.u_max_m)
        inside_v = (v >= r.v_min_m) & (v <= r.v_max_m)
        return inside_v[:, None] & inside_u[None, :]

    def save_before(self, out_dir: Path, data: mujoco.MjData, soil: SoilMap) -> None:
        """Write the clean reference (the panel with no soil), the before image and the mask."""
        iio.imwrite(out_dir / CLEAN_FILE, self.surface_image(data, soil.cleared()))
        iio.imwrite(out_dir / BEFORE_FILE, self.surface_image(data, soil))
        iio.imwrite(out_dir / MASK_FILE, (self.region_mask() * 255).astype(np.uint8))

    def save_after(self, out_dir: Path, data: mujoco.MjData, soil: SoilMap) -> None:
        iio.imwrite(out_dir / AFTER_FILE, self.surface_image(data, soil))


class CameraView(NamedTuple):
    """A free camera of MuJoCo's viewer: it looks at ``lookat_m`` from ``distance_m`` away,
    along azimuth and elevation in degrees (MuJoCo's convention: forward is
    ``(cos el cos az, cos el sin az, sin el)``)."""

    lookat_m: np.ndarray  # (3,) world
    distance_m: float
    azimuth_deg: float
    elevation_deg: float


FOLLOW_AZIMUTH_DEG = 35.0  # off the line from the base to the patch: arm and patch side by side
FOLLOW_ELEVATION_DEG = -18.0  # a little from above
FOLLOW_DISTANCE_M = 2.8  # the arm's reach and a 0.6 m patch in a 45 deg field of view


def follow_view(cell: Cell, data: mujoco.MjData, patch_index: int) -> CameraView:
    """A view of the arm and the patch it cleans: looking from behind and beside the base at
    the point half way between the shoulder and the patch's centre."""
    first_joint = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_JOINT, cell.arm.joint_names[0])
    shoulder_0 = data.xpos[cell.model.jnt_bodyid[first_joint]]
    patch = cell.job.patches[patch_index].prior
    region = patch.region
    centre_0 = patch.plane.to_world(
        0.5 * (region.u_min_m + region.u_max_m), 0.5 * (region.v_min_m + region.v_max_m)
    )
    towards = centre_0 - shoulder_0
    heading_deg = float(np.degrees(np.arctan2(towards[1], towards[0])))
    return CameraView(
        0.5 * (shoulder_0 + centre_0), FOLLOW_DISTANCE_M, heading_deg + FOLLOW_AZIMUTH_DEG,
        FOLLOW_ELEVATION_DEG,
    )  # fmt: skip


def set_free_camera(camera: mujoco.MjvCamera, view: CameraView) -> None:
    """Point a free camera (the viewer's, or a renderer's) at ``view``."""
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = view.lookat_m
    camera.distance = view.distance_m
    camera.azimuth = view.azimuth_deg
    camera.elevation = view.elevation_deg
