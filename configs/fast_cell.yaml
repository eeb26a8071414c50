# The default front on a cheaper cell, for studies that run many jobs (cabclean tune, sweep,
# the soak): the sponge's 25 cells pushed out of the surface by explicit penalty forces rather
# than MuJoCo's contacts, a 2 ms physics step and the control at 500 Hz, one control step per
# physics step, as a UR's RTDE runs it. The reference cell (configs/cab_front.yaml, the default)
# stays what the figures are judged on: each model's figures are side by side in BENCHMARKS.md
# (issue 34). Quiet, on the 2-core machine, its loop takes 13.6-14.7 s (47-50x real time)
# against 48 s, and every criterion holds: force spread 0.258 against 0.263 N, max pad tilt
# 2.89 against 2.82 deg, all the soil removed.
#
#   cabclean run configs/fast_cell.yaml
#   cabclean run configs/fast_cell.yaml --set task.scope=patch
surface:
  kind: cab_front
sim:
  cell_contact: penalty
  timestep_s: 0.002
control:
  rate_hz: 500
