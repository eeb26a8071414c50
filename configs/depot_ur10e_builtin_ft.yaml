# The depot profile with UR's built-in F/T sensor (issue 31, item 7): configs/depot_ur10e.yaml
# with sensor.kind ur_builtin and every other key the same (tests/test_depot_profile.py). The
# sensor reads at the flange, the tool's weight and the mount's to remove; its datasheet's
# +-5.0 N precision is a quarter of the 20 N set point (BENCHMARKS.md, "Depot profile").
#
#   cabclean run configs/depot_ur10e_builtin_ft.yaml --set task.scope=patch
surface:
  kind: cab_front
task:
  scope: front
  approach_facing: lean  # land flat on the lean-back (configs/depot_ur10e.yaml)
  max_jerk_m_s3: 1.0  # eased turns (configs/depot_ur10e.yaml)
  top_row_speed_m_s: 0.04  # the top row over the windscreen's edges (configs/depot_ur10e.yaml)
  step_jerk_m_s3: 0.2  # eased steps between passes (configs/depot_ur10e.yaml)
  force_ramp_s: 1.0  # a longer force ramp (configs/depot_ur10e.yaml)
sim:
  controller_model: own  # its own copy of the arm and tool (arm/model.py), as on a real arm
sensor:
  kind: ur_builtin  # a UR10e's own sensor, read at the flange (sim/ft_sensor.py, UR datasheet)
control:
  rate_hz: 500  # UR e-Series RTDE torque rate
  identify_payload: true  # UR's payload estimation: static poses, least squares (issue 31, 5)
  # Friction feed-forward at the world's figures (below): what an identification would give.
  friction_comp_nm: [8, 8, 6, 2, 2, 2]
  friction_viscous_comp_nm_s: [10, 10, 6, 2, 2, 2]
  friction_force_axis: loop  # and along the force axis (configs/depot_ur10e.yaml)
  # A momentum observer of what the feed-forward misses (stiction at a joint's reversal). It
  # must assume the whole loop's delay: the state it reads is 2 ms old and the torque it sent
  # acts 2 ms later over one 2 ms control step (2 + 2 + 2 ms); assuming 2 ms, it aborts at
  # the first contact, 4 ms snags in the sweep (BENCHMARKS.md, "Depot profile").
  disturbance_observer_hz: 25  # 20 Hz: the patch, not the front (its 5th patch)
  disturbance_observer_delay_s: 0.006
  # Retuned on the patch for friction with 2 ms each way (BENCHMARKS.md, "Depot profile"):
  # with the defaults the first contact shakes the arm to its torque limits within 0.1 s.
  # Then with cabclean tune on the patch (2026-12-21, 12 trials): 150 / 600 / 15 and force_kd 20
  # before; the whole front's force spread 0.48 N to 0.37 N, its max pad tilt 2.84 to 2.47 deg.
  moment_kp: 160  # default 350 (configs/ur10e_500hz.yaml's 200 still saturated at contact)
  moment_ki: 450  # default 1500
  moment_kd: 15  # default 25
  force_kd: 26  # default 40: damping of tool-z velocity measured 2 ms late
faults:
  # RTDE timing: 2 ms each way (e-Series latency, BENCHMARKS.md "The control rate of a real
  # arm"), +-0.5 ms jitter, 1 % late state packets, 1 % lost commands ("A real cell's errors").
  delay_s: 0.002
  delay_jitter_s: 0.0005
  late_packet_rate: 0.01
  missed_cycle_rate: 0.01
  # Joint friction of a UR's order (Kovincic et al. 2019 fit per-joint Coulomb and viscous
  # friction on a UR5; a UR10e's own values are our assumption until identified on the arm).
  joint_friction_nm: [8, 8, 6, 2, 2, 2]
  joint_viscous_nm_s: [10, 10, 6, 2, 2, 2]
  model_error: 0.05  # 5 % on every body's mass, centre of mass and inertia (issue 31, 7)
  payload_kg: 0.2  # in the world alone: the controller is not told of it (issue 31, 7)
