# The whole-front job on a depot rail given explicitly: a linear axis along world y (across the
# cab) at x = -0.80 m and z = 1.02 m, from y = -1.5 to 1.5 m. The cab front spans u = y in
# [-1.35, 1.35]; 0.15 m more at each end lets the base stand a little outboard of the edges,
# where the front has turned 23 deg back in plan. The job starts with the base at the first
# station and moves it between stations, the tool held off the surface. (This is also the rail
# a job uses when robot.rail is null.)
#
#   cabclean run configs/rail.yaml
surface:
  kind: cab_front
robot:
  base_pos_m: [-0.80, 0.62, 1.02]  # on the rail; the job moves the base to its first station
  rail:
    start_m: [-0.80, -1.50, 1.02]
    end_m: [-0.80, 1.50, 1.02]
    max_speed_m_s: 0.5
    max_accel_m_s2: 0.5
task:
  scope: front
