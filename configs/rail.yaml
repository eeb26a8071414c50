# The default trial with the arm's base on a depot rail: a linear axis along world y (across the
# cab) at the default base's x and z, from y = -1.5 to 1.5 m. The cab front spans u = y in
# [-1.35, 1.35]; 0.15 m more at each end lets the base stand a little outboard of the edges,
# where the front has turned 23 deg back in plan. The base starts at robot.base_pos_m
# (s = 2.12 m along the rail) and the rail holds it there: one patch, as in the default trial.
# Moving between stations comes with the whole-front job.
#
#   cabclean run configs/rail.yaml
surface:
  kind: cab_front
robot:
  rail:
    start_m: [-0.80, -1.50, 1.02]
    end_m: [-0.80, 1.50, 1.02]
