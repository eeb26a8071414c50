"""An arm whose MJCF drives its joints with position servos, as MuJoCo Menagerie's Franka Emika
Panda does (``general`` actuators with an affine bias, a ``forcerange`` of 87 N m on the four
big joints and 12 N m on the wrist's three): it loads through ``robot.mjcf`` as torque motors
at those limits, and the controller holds its torques to them."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cabclean.arm.mjcf import load_arm_spec
from cabclean.arm.reach import arm_on_base
from cabclean.config import load_config

ARM7 = Path(__file__).resolve().parents[1] / "src/cabclean/arm/robots/arm7.xml"
FORCE_RANGE_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # Franka's published joint torques


def servo_arm7(folder: Path) -> Path:
    """arm7 with its motors replaced by position servos in the Panda's convention: the class
    default's force range 87 N m, the wrist's own 12 N m, a control range in radians."""
    spec = mujoco.MjSpec.from_file(str(ARM7))
    joints = [a.target for a in spec.actuators]
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    for k, (joint, limit_nm) in enumerate(zip(joints, FORCE_RANGE_NM, strict=True)):
        servo = spec.add_actuator(name=f"actuator{k + 1}", target=joint)
        servo.trntype = mujoco.mjtTrn.mjTRN_JOINT
        servo.gainprm[0] = 2000.0
        servo.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        servo.biasprm[:3] = [0.0, -2000.0, -200.0]
        servo.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        servo.ctrlrange = [-2.9, 2.9]
        servo.forcerange = [-limit_nm, limit_nm]
    spec.compile()
    path = folder / "servo_arm7.xml"
    path.write_text(spec.to_xml())
    return path


def test_position_servos_become_motors_at_their_force_range(tmp_path: Path) -> None:
    spec, _ = load_arm_spec(servo_arm7(tmp_path), "flange")
    model = spec.compile()
    np.testing.assert_array_equal(model.actuator_gainprm[:, 0], 1.0)
    np.testing.assert_array_equal(model.actuator_biastype, mujoco.mjtBias.mjBIAS_NONE)
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], FORCE_RANGE_NM)
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 0], -np.array(FORCE_RANGE_NM))


def test_the_robot_reads_the_wrist_limit_of_12_n_m(tmp_path: Path) -> None:
    config = load_config(None, [f"robot.mjcf={servo_arm7(tmp_path)}", "robot.base_yaw_deg=0"])
    arm = arm_on_base(config, np.array(config.robot.base_pos_m)).arm
    assert arm.joint_names[-3:] == ("arm/joint5", "arm/joint6", "arm/joint7")
    np.testing.assert_array_equal(arm.torque_limit_nm, FORCE_RANGE_NM)


def test_a_servo_without_a_force_range_is_refused_by_name(tmp_path: Path) -> None:
    path = servo_arm7(tmp_path)
    spec = mujoco.MjSpec.from_file(str(path))
    spec.actuators[6].forcerange = [0.0, 0.0]
    spec.actuators[6].forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
    path.write_text(spec.to_xml())
    with pytest.raises(
        ValueError, match="actuator 'actuator7' of joint 'joint7' has no force range"
    ):
        load_arm_spec(path, "flange")
