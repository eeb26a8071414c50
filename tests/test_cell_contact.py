"""The cells' tangent planes (sim.contact) against MuJoCo's own sphere-on-heightfield contacts."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cabclean.sim.contact import CellPlanes, add_cell_planes, mixed_pair_parameters
from cabclean.sim.surfaces import SURFACE_GEOM

RADIUS_M = 0.008
GRID = 21  # samples a side, 10 mm apart
SIDE_M = 0.2


def ball_on_heightfield(planes: bool) -> mujoco.MjModel:
    """A rough, turned and moved heightfield with a step, and a free ball meeting it: through
    its tangent plane with ``planes``, else through the prisms (MuJoCo's own collision)."""
    rng = np.random.default_rng(3)
    heights = rng.uniform(0.0, 0.3, (GRID, GRID))
    heights[:, 12:] += 0.6  # a 12 mm step of the windscreen recess's kind, over one column
    spec = mujoco.MjSpec()
    spec.add_hfield(
        name="field", size=[SIDE_M / 2, SIDE_M / 2, 0.02, 0.05], nrow=GRID, ncol=GRID,
        userdata=(heights / heights.max()).ravel().tolist(),
    )  # fmt: skip
    spec.worldbody.add_geom(
        name=SURFACE_GEOM, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="field",
        pos=[0.3, -0.2, 0.5], quat=[0.9, 0.3, -0.2, 0.25], solref=[0.002, 1.0],
        friction=[0.6, 0.005, 0.0001], contype=1, conaffinity=2,
    )  # fmt: skip
    ball = spec.worldbody.add_body(name="ball")
    ball.add_freejoint()
    ball.add_geom(
        name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[RADIUS_M, 0, 0],
        friction=[0.35, 0.005, 0.0001], contype=0 if planes else 2, conaffinity=0 if planes else 1,
    )  # fmt: skip
    if planes:
        add_cell_planes(spec, ["ball"], SURFACE_GEOM)
    return spec.compile()


def ball_positions(prisms: mujoco.MjModel, count: int) -> np.ndarray:
    """Ball centres pressed 1 mm into the heightfield past where MuJoCo first finds a contact,
    over random points of its grid, in world axes."""
    rng = np.random.default_rng(5)
    data = mujoco.MjData(prisms)
    g = mujoco.mj_name2id(prisms, mujoco.mjtObj.mjOBJ_GEOM, SURFACE_GEOM)
    p_0H, R_0H = prisms.geom_pos[g], np.zeros(9)
    mujoco.mju_quat2Mat(R_0H, prisms.geom_quat[g])
    centres = []
    for _ in range(count):
        x, y = rng.uniform(-0.08, 0.08, 2)
        for z in np.arange(0.04, 0.0, -0.0002):  # lowered until it touches
            data.qpos[:3] = p_0H + R_0H.reshape(3, 3) @ [x, y, z]
            mujoco.mj_forward(prisms, data)
            if data.ncon:
                break
        centres.append(p_0H + R_0H.reshape(3, 3) @ [x, y, z - 0.001])
    return np.array(centres)


def deepest_contact(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[float, np.ndarray]:
    """The largest penetration among the ball's contacts, and its normal (out of the surface)."""
    k = int(np.argmin(data.contact.dist[: data.ncon]))
    return -float(data.contact.dist[k]), data.contact.frame[k, :3].copy()


def test_a_tangent_plane_meets_the_ball_as_deep_as_the_heightfields_deepest_prism() -> None:
    prisms, planes = ball_on_heightfield(planes=False), ball_on_heightfield(planes=True)
    d_prisms, d_planes = mujoco.MjData(prisms), mujoco.MjData(planes)
    placer = CellPlanes(planes, ["ball"], SURFACE_GEOM)
    for centre in ball_positions(prisms, 60):
        d_prisms.qpos[:3] = d_planes.qpos[:3] = centre
        mujoco.mj_forward(prisms, d_prisms)
        mujoco.mj_kinematics(planes, d_planes)
        placer.place(d_planes)
        mujoco.mj_forward(planes, d_planes)
        assert d_planes.ncon == 1
        depth_prisms, normal_prisms = deepest_contact(prisms, d_prisms)
        depth_planes, normal_planes = deepest_contact(planes, d_planes)
        assert depth_planes == pytest.approx(depth_prisms, abs=1e-9)
        assert np.degrees(np.arccos(min(1.0, normal_planes @ normal_prisms))) < 0.01


def test_a_ball_out_of_reach_of_the_heightfield_meets_no_plane() -> None:
    planes = ball_on_heightfield(planes=True)
    data = mujoco.MjData(planes)
    data.qpos[:3] = ball_positions(ball_on_heightfield(planes=False), 1)[0] + [0.0, 0.0, 0.5]
    mujoco.mj_kinematics(planes, data)
    CellPlanes(planes, ["ball"], SURFACE_GEOM).place(data)
    mujoco.mj_forward(planes, data)
    assert data.ncon == 0


def test_the_pair_mixes_ball_and_surface_as_mujoco_mixes_their_own_contact() -> None:
    prisms, planes = ball_on_heightfield(planes=False), ball_on_heightfield(planes=True)
    d_prisms, d_planes = mujoco.MjData(prisms), mujoco.MjData(planes)
    centre = ball_positions(prisms, 1)[0]
    d_prisms.qpos[:3] = d_planes.qpos[:3] = centre
    mujoco.mj_forward(prisms, d_prisms)
    mujoco.mj_kinematics(planes, d_planes)
    CellPlanes(planes, ["ball"], SURFACE_GEOM).place(d_planes)
    mujoco.mj_forward(planes, d_planes)
    theirs, ours = d_prisms.contact[0], d_planes.contact[0]
    assert ours.dim == theirs.dim == 3
    np.testing.assert_allclose(ours.solref, theirs.solref)
    np.testing.assert_allclose(ours.solimp, theirs.solimp)
    np.testing.assert_allclose(ours.friction, theirs.friction)
    assert theirs.solref[0] == pytest.approx(0.011)  # (0.002 + 0.02) / 2: a mix, not either


def test_geoms_of_unequal_priority_are_refused_by_name() -> None:
    spec = mujoco.MjSpec()
    a = spec.worldbody.add_geom(name="a", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0])
    b = spec.worldbody.add_geom(name="b", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0])
    b.priority = 1
    with pytest.raises(ValueError, match="'a' and 'b'"):
        mixed_pair_parameters(a, b)
