"""The rail in the world: a carriage on a slide joint with a position servo, and its motion.

The slide joint's value is the rail coordinate ``s_m`` itself (its ``ref`` is the start's
coordinate, so the model's initial configuration has the base at ``robot.base_pos_m``). The
servo is MuJoCo's position actuator, ``force = kp (ctrl - s) - kv s_dot``; ``RailServo`` feeds
it the trapezoidal reference plus ``(kv v_ref + m a_ref) / kp``, so the PD law acts on the
position and speed errors alike and the moving mass m (carriage, arm and tool) gets the force
its reference acceleration needs: the carriage neither lags in the cruise nor overshoots the
acceleration bound where the profile's acceleration steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cabclean.config import RailConfig
from cabclean.rail import TrapezoidMove, rail_axis_0, rail_coordinate_m, rail_travel_m

RAIL_JOINT = "rail"
RAIL_ACTUATOR = "rail_servo"
CARRIAGE_BODY = "rail_carriage"
CARRIAGE_SIZE_M = (0.40, 0.40, 0.06)  # the carriage plate (inertia; its pedestal is visual)
BEAM_HALF_WIDTH_M = 0.08
BEAM_RGBA = (0.45, 0.45, 0.42, 1.0)


def add_rail(spec: mujoco.MjSpec, rail: RailConfig, base_pos_m: np.ndarray) -> mujoco.MjsBody:
    """The carriage, its slide joint and servo, and a beam under the travel; returns the carriage.

    The carriage's frame is the world's, translated to the base: the arm attaches under it.
    """
    travel_m = rail_travel_m(rail)
    s_start_m = rail_coordinate_m(rail, base_pos_m)
    carriage = spec.worldbody.add_body(name=CARRIAGE_BODY, pos=base_pos_m.tolist())
    carriage.explicitinertial = True
    carriage.mass = rail.carriage_mass_kg
    carriage.inertia = _box_inertia(rail.carriage_mass_kg, CARRIAGE_SIZE_M)
    carriage.add_joint(
        name=RAIL_JOINT, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=rail_axis_0(rail).tolist(),
        ref=s_start_m, range=[0.0, travel_m], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )  # fmt: skip
    servo = spec.add_actuator(
        name=RAIL_ACTUATOR, trntype=mujoco.mjtTrn.mjTRN_JOINT, target=RAIL_JOINT
    )
    servo.set_to_position(kp=rail.servo_stiffness_n_m, kv=rail.servo_damping_ns_m)
    drop_0 = np.array([0.0, 0.0, base_pos_m[2]])
    spec.worldbody.add_geom(
        name="rail_beam", type=mujoco.mjtGeom.mjGEOM_BOX, size=[BEAM_HALF_WIDTH_M, 0.0, 0.02],
        fromto=np.concatenate([np.array(rail.start_m) - drop_0, np.array(rail.end_m) - drop_0]),
        rgba=BEAM_RGBA, group=1, contype=0, conaffinity=0,
    )  # fmt: skip
    return carriage


def _box_inertia(mass_kg: float, size_m: tuple[float, float, float]) -> list[float]:
    """Principal moments of inertia of a solid box of full side lengths ``size_m``."""
    a, b, c = np.square(size_m)
    return [mass_kg * (b + c) / 12, mass_kg * (a + c) / 12, mass_kg * (a + b) / 12]


@dataclass(frozen=True)
class RailIndex:
    """Addresses of the rail's slide joint and servo in the compiled model."""

    qpos_adr: int
    dof_adr: int
    actuator_id: int
    travel_m: float
    moving_mass_kg: float  # the carriage and everything on it

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> RailIndex | None:
        """The rail's addresses, or None when the cell has no rail."""
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, RAIL_JOINT)
        if joint < 0:
            return None
        return cls(
            int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint]),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, RAIL_ACTUATOR),
            float(model.jnt_range[joint, 1]),
            float(model.body_subtreemass[model.jnt_bodyid[joint]]),
        )  # fmt: skip


def rail_position_m(data: mujoco.MjData, rail: RailIndex) -> float:
    """The carriage's rail coordinate now (0 at ``robot.rail.start_m``)."""
    return float(data.qpos[rail.qpos_adr])


class RailServo:
    """Moves the carriage rest to rest on trapezoidal profiles; holds it between moves.

    Call ``update(t_s)`` every step before ``mj_step2`` (or ``mj_step``): it sets the servo's
    control from the reference of that instant.
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, rail: RailIndex, config: RailConfig
    ) -> None:
        self.data = data
        self.rail = rail
        self.config = config
        a = rail.actuator_id
        self._kp_n_m = float(model.actuator_gainprm[a, 0])
        self._kv_ns_m = float(-model.actuator_biasprm[a, 2])
        self._from_m = rail_position_m(data, rail)
        self._move = TrapezoidMove.plan(0.0, config.max_speed_m_s, config.max_accel_m_s2)
        self._start_s = 0.0
        self.update(float(data.time))

    @property
    def target_m(self) -> float:
        """Where the current move ends (or the held position)."""
        return self._from_m + self._move.distance_m

    def arrival_s(self) -> float:
        """Time at which the current move's reference comes to rest."""
        return self._start_s + self._move.duration_s

    def move_to(self, s_m: float, t_s: float) -> float:
        """Start a move from the held position to rail coordinate ``s_m``; returns its arrival.

        Moves run rest to rest: a move commanded before the last one's arrival is refused.
        """
        if not 0.0 <= s_m <= self.rail.travel_m:
            raise ValueError(
                f"rail target {s_m:.4f} m is outside the travel [0, {self.rail.travel_m:.4f}] m"
            )
        if t_s < self.arrival_s():
            raise RuntimeError(f"the rail is still moving until t = {self.arrival_s():.3f} s")
        self._from_m = self.target_m
        self._move = TrapezoidMove.plan(
            s_m - self._from_m, self.config.max_speed_m_s, self.config.max_accel_m_s2
        )
        self._start_s = t_s
        return self.arrival_s()

    def reference(self, t_s: float) -> tuple[float, float, float]:
        """The reference rail coordinate, speed and acceleration at ``t_s``."""
        covered_m, speed_m_s, accel_m_s2 = self._move.at(t_s - self._start_s)
        return self._from_m + covered_m, speed_m_s, accel_m_s2

    def update(self, t_s: float) -> None:
        """Set the servo's control for time ``t_s``."""
        self.data.ctrl[self.rail.actuator_id] = self.control_at(t_s)

    def control_at(self, t_s: float) -> float:
        """The servo's control for time ``t_s``: the reference, and its speed and acceleration
        through the servo's gains (the module's docstring)."""
        s_m, speed_m_s, accel_m_s2 = self.reference(t_s)
        force_n = self._kv_ns_m * speed_m_s + self.rail.moving_mass_kg * accel_m_s2
        return s_m + force_n / self._kp_n_m
