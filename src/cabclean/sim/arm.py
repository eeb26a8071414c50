"""Any MJCF arm as a torque-controlled robot, and its adapter to the ``Robot`` protocol.

The arm's hinge joints are driven by ``motor`` actuators whose control range is the joint torque
limit; an arm that comes with position servos gets motors with the same force range instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from cabclean.jit import MAT, VEC, args, kernel
from cabclean.robot import ArmDynamics, RobotState

BUILTIN_UR10E = Path(__file__).parent / "robots" / "ur10e.xml"
ARM_PREFIX = "arm/"


class ArmModelError(ValueError):
    """An arm model that cannot be used; the message names the problem and what exists."""


@dataclass(frozen=True)
class FlangeMount:
    """Where the tool goes: a body of the arm and the flange pose in that body."""

    body_name: str
    pos: np.ndarray  # (3,)
    quat: np.ndarray  # (4,) w, x, y, z


def load_arm_spec(path: Path | None, flange: str) -> tuple[mujoco.MjSpec, FlangeMount]:
    """Read an arm, check it, and make every actuated hinge a torque motor.

    ``flange`` names a site (its pose is the flange frame N) or a body (its frame is N).
    """
    path = BUILTIN_UR10E if path is None else Path(path)
    if not path.is_file():
        raise ArmModelError(f"robot.mjcf: no such file {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises plain ValueError with its parser's message
        first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ArmModelError(f"robot.mjcf: {path} does not load: {first_line}") from exc
    hinges = [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
    if not hinges:
        kinds = sorted({str(j.type).split("_")[-1].lower() for j in spec.joints}) or ["none"]
        raise ArmModelError(f"robot.mjcf: {path} has no hinge joints (joints: {', '.join(kinds)})")
    _check_ranges(hinges)
    _torque_motors(spec, hinges)
    return spec, _find_flange(spec, flange, path)


def _check_ranges(hinges: list[mujoco.MjsJoint]) -> None:
    """A hinge's range is none (unlimited: ``limited="false"``, no range, or ``0 0`` left to
    autolimits) or low < high.

    MuJoCo leaves a hinge with a zero-width range such as ``0.3 0.3`` unlimited without a word;
    a user who wrote one meant something else.
    """
    for joint in hinges:
        low, high = joint.range
        limited = joint.limited
        unset = low == high == 0.0 and limited == mujoco.mjtLimited.mjLIMITED_AUTO
        if limited != mujoco.mjtLimited.mjLIMITED_FALSE and not unset and low >= high:
            raise ArmModelError(
                f"robot.mjcf: hinge joint '{joint.name}' has the range [{low:g}, {high:g}], "
                "empty or of zero width; give it low < high, or no range (unlimited)"
            )


def _find_flange(spec: mujoco.MjSpec, flange: str, path: Path) -> FlangeMount:
    site = spec.site(flange)
    if site is not None:
        return FlangeMount(site.parent.name, np.array(site.pos), np.array(site.quat))
    body = spec.body(flange)
    if body is not None:
        return FlangeMount(body.name, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    sites = ", ".join(s.name for s in spec.sites if s.name) or "none"
    bodies = ", ".join(b.name for b in spec.bodies if b.name and b.name != "world") or "none"
    raise ArmModelError(
        f"robot.flange: no site or body '{flange}' in {path.name} "
        f"(sites: {sites}; bodies: {bodies})"
    )


def _torque_motors(spec: mujoco.MjSpec, hinges: list[mujoco.MjsJoint]) -> None:
    """One motor per hinge; position servos become motors with the same force range."""
    by_joint = {a.target: a for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT}
    for joint in hinges:
        actuator = by_joint.get(joint.name)
        if actuator is None:
            raise ArmModelError(
                f"robot.mjcf: hinge joint '{joint.name}' has no actuator; "
                f"actuated joints: {', '.join(sorted(by_joint)) or 'none'}"
            )
        is_motor = actuator.biastype == mujoco.mjtBias.mjBIAS_NONE and actuator.gainprm[0] == 1
        if is_motor and actuator.ctrllimited == mujoco.mjtLimited.mjLIMITED_TRUE:
            continue
        limit = _torque_limit(actuator, joint)
        actuator.set_to_motor()
        actuator.gear[0] = 1.0
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = [-limit, limit]


def _torque_limit(actuator: mujoco.MjsActuator, joint: mujoco.MjsJoint) -> float:
    if actuator.forcelimited == mujoco.mjtLimited.mjLIMITED_TRUE or np.any(actuator.forcerange):
        return float(np.max(np.abs(actuator.forcerange)))
    if np.any(joint.actfrcrange):
        return float(np.max(np.abs(joint.actfrcrange)))
    raise ArmModelError(
        f"robot.mjcf: actuator '{actuator.name}' of joint '{joint.name}' has no force range "
        "to turn into a torque limit"
    )


@dataclass(frozen=True)
class ArmIndex:
    """Addresses of the arm's joints, actuators and flange in the compiled model."""

    joint_names: tuple[str, ...]
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    flange_site: int
    torque_limit_nm: np.ndarray
    joint_range_rad: np.ndarray  # (n, 2)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, flange_site: str) -> ArmIndex:
        names, qpos, dofs, actuators, limits = [], [], [], [], []
        for a in range(model.nu):
            if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
                continue
            j = model.actuator_trnid[a, 0]
            if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                continue
            names.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j))
            qpos.append(model.jnt_qposadr[j])
            dofs.append(model.jnt_dofadr[j])
            actuators.append(a)
            limits.append(np.max(np.abs(model.actuator_ctrlrange[a])))
        joints = [model.actuator_trnid[a, 0] for a in actuators]
        ranges = np.array(
            [model.jnt_range[j] if model.jnt_limited[j] else (-np.inf, np.inf) for j in joints]
        )
        return cls(
            tuple(names), np.array(qpos), np.array(dofs), np.array(actuators),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, flange_site),
            np.array(limits), ranges,
        )  # fmt: skip


@kernel(args(VEC, "int64", "int64"), inline=True)
def mujoco_reading(sensordata: np.ndarray, force_adr: int, torque_adr: int) -> np.ndarray:
    """MuJoCo's F/T sensor data (``MjData.sensordata``) as a real sensor reports it: what the
    tool exerts on the sensor, the opposite of what MuJoCo's sensors give."""
    reading = np.empty(6)
    for k in range(3):
        reading[k] = -sensordata[force_adr + k]
        reading[3 + k] = -sensordata[torque_adr + k]
    return reading


def _block(addresses: np.ndarray) -> slice | np.ndarray:
    """A slice when the addresses are contiguous (cheaper to index with), else the addresses."""
    first = int(addresses[0])
    contiguous = bool(np.all(np.diff(addresses) == 1))
    return slice(first, first + len(addresses)) if contiguous else addresses


class MujocoArm:
    """The ``Robot`` protocol served from a MuJoCo simulation.

    Call ``dynamics()`` between ``mj_step1`` and ``mj_step2`` so M, J and the bias forces match
    the state; the F/T reading is the one of the last completed step, as on a real sensor.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, index: ArmIndex) -> None:
        self.model = model
        self.data = data
        self.index = index
        n = len(index.dof_adr)
        self._dof_block = _block(index.dof_adr)
        self._qpos_block = _block(index.qpos_adr)
        self._actuator_block = _block(index.actuator_ids)
        self._M_full = np.zeros((model.nv, model.nv))
        self._jac = np.zeros((6, model.nv))
        self._jac_dot = np.zeros((6, model.nv))
        self._reading_F = np.zeros(6)
        self._n = n
        # Views of the buffers read every step, made once: MjData's arrays never move, and
        # each attribute access would make a new view.
        site = index.flange_site
        self._jac_rows = (self._jac[:3], self._jac[3:], self._jac_dot[:3], self._jac_dot[3:])
        self._qpos, self._qvel, self._ctrl = data.qpos, data.qvel, data.ctrl
        self._qfrc_bias = data.qfrc_bias
        self._site_xpos, self._site_xmat = data.site_xpos[site], data.site_xmat[site]
        self._site_body = int(model.site_bodyid[site])
        self._dofs = np.ascontiguousarray(index.dof_adr, dtype=np.int64)

    @property
    def n_joints(self) -> int:
        return self._n

    @property
    def torque_limit_nm(self) -> np.ndarray:
        return self.index.torque_limit_nm

    @property
    def joint_range_rad(self) -> np.ndarray:
        return self.index.joint_range_rad

    def set_reading(self, reading_F: np.ndarray) -> None:
        """The value the F/T sensor reports: the wrench the tool exerts on it, in frame F.

        MuJoCo's ``force``/``torque`` sensors give the opposite, what the parent body exerts on
        the tool; ``mujoco_reading`` turns one into the other. Faults are added before this.
        """
        self._reading_F = reading_F

    def state(self) -> RobotState:
        return RobotState(
            self.data.time, self._qpos[self._qpos_block].copy(),
            self._qvel[self._dof_block].copy(), self._reading_F,
        )  # fmt: skip

    def dynamics(self) -> ArmDynamics:
        m, d = self.model, self.data
        jacp, jacr, jacp_dot, jacr_dot = self._jac_rows
        mujoco.mj_fullM(m, d, self._M_full)
        mujoco.mj_jacSite(m, d, jacp, jacr, self.index.flange_site)
        mujoco.mj_jacDot(m, d, jacp_dot, jacr_dot, self._site_xpos, self._site_body)
        M, bias_q, R_0N, J_0N, Jdot_qdot_0N = _arm_terms(
            self._M_full, self._jac, self._jac_dot, self._qvel, self._qfrc_bias,
            self._site_xmat, self._dofs,
        )  # fmt: skip
        return ArmDynamics(M, bias_q, self._site_xpos.copy(), R_0N, J_0N, Jdot_qdot_0N)

    def apply_torque(self, tau_nm: np.ndarray) -> None:
        self._ctrl[self._actuator_block] = tau_nm


@kernel(args(MAT, MAT, MAT, VEC, VEC, VEC, "int64[::1]"), inline=True)
def _arm_terms(
    M_full: np.ndarray, jac: np.ndarray, jac_dot: np.ndarray, qvel: np.ndarray,
    qfrc_bias: np.ndarray, site_xmat: np.ndarray, dofs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The arm's own rows and columns of the model's terms (``dofs``): M, C + g, the flange's
    orientation (from its row-major ``site_xmat``), its Jacobian and its ``Jdot qdot``."""
    n = dofs.size
    M = np.empty((n, n))
    J = np.empty((6, n))
    Jdot_qdot = np.zeros(6)
    bias_q = np.empty(n)
    for a in range(n):
        i = dofs[a]
        bias_q[a] = qfrc_bias[i]
        for b in range(n):
            M[a, b] = M_full[i, dofs[b]]
        for r in range(6):
            J[r, a] = jac[r, i]
            Jdot_qdot[r] += jac_dot[r, i] * qvel[i]
    return M, bias_q, site_xmat.reshape(3, 3).copy(), J, Jdot_qdot
