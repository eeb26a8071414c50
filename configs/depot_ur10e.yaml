# The depot profile (issue 31, item 7): the UR10e as a depot's cell would run it, with the
# errors of a real arm rather than the ideal cell of configs/cab_front.yaml. The ideal cell
# stays the reference; each figure below says where it comes from.
#
#   cabclean run configs/depot_ur10e.yaml                          # the whole front, 0.1 m/s
#   cabclean run configs/depot_ur10e.yaml --set task.scope=patch   # the single patch
#
# configs/depot_ur10e_builtin_ft.yaml is the same with UR's own sensor at the flange.
surface:
  kind: cab_front
task:
  scope: front
  # Land the pad on the coarse shape's lean under each raster's first vertex: the second row
  # starts above the front's lean-back, 11 deg off its patch's plane, and turning the pad flat
  # there under the lowered moment loop overshot the force by 17-20 % (BENCHMARKS.md).
  approach_facing: lean
  # The raster's turns and its start eased (default 5 m/s^3): the joints start and reverse
  # more gently against their friction; at the sweep's start the force spiked to 22.7 N.
  max_jerk_m_s3: 1.0
  # The top row slowed: its passes cross the windscreen's side edges, the first with nothing
  # felt before and the second dropping in (4.3 deg at 0.1 m/s, 2.6 at 0.05 in the probe), and
  # its steps bring the pad's lower edge onto the recess's bottom edge. The pace cannot slow
  # for them here: the moments' noise alone felt as lags above edge_lag_s in 28 % of the front
  # (BENCHMARKS.md, "The whole front within the bounds"). At 0.05 m/s the front's worst was
  # 3.05 deg.
  top_row_speed_m_s: 0.04
  # The steps between passes eased further (1 m/s^3 above): the top row's max tilt came where a
  # step brings the pad's lower cells onto the recess's 12 mm bottom edge, the plane under the
  # pad turning 1.9 deg there and the tool 5.6, 3.4 deg off it (2.6 at 0.2 m/s^3, BENCHMARKS.md).
  step_jerk_m_s3: 0.2
  # A longer force ramp (default 0.6 s): the first patch overshot by 11.5 % at the ramp's end,
  # the force stuck while the pad turned flat and then led the set point (7.9 % at 1.0 s).
  force_ramp_s: 1.0
sim:
  controller_model: own  # its own copy of the arm and tool (arm/model.py), as on a real arm
sensor:
  kind: external  # an ATI Axia80 / Robotiq FT 300-S class sensor at the tool (sim/ft_sensor.py)
control:
  rate_hz: 500  # UR e-Series RTDE torque rate
  identify_payload: true  # UR's payload estimation: static poses, least squares (issue 31, 5)
  # Friction feed-forward at the world's figures (below): what an identification would give.
  friction_comp_nm: [8, 8, 6, 2, 2, 2]
  friction_viscous_comp_nm_s: [10, 10, 6, 2, 2, 2]
  # ... and along the force axis at the rate the force loop asks for (its drive over its
  # damping) and the set point's ramp squashes the pad: the reference's own rate there is 0,
  # and the joints stuck and slipped through the force ramp (BENCHMARKS.md, "Depot profile").
  friction_force_axis: loop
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
