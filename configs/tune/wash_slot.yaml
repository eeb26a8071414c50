# The Pareto front of the wash slot's robot time against force spread and pad tilt (issue 33):
# a `cabclean tune --spec` file searching the keys configs/wash_slot.yaml sets, around its
# values, under every bound of the default job. Run it on the wash slot's configuration:
#
#   cabclean tune configs/wash_slot.yaml --spec configs/tune/wash_slot.yaml --workers 1 \
#     --trials 30 --seed 33 --out runs/tune-wash-slot
#
# A trial is the whole front (36-62 s of wall time alone). Each item reads as the option of its
# list's name (--param, --objective, --constraint) takes it.
param:  # in brackets the values of the study of BENCHMARKS (70 trials, at 04efda4), which searched
  # the steps between passes unblended, at 0.75-1.25 m/s2 and 7.5-12.5 m/s3 (the top row's
  # 0.5-0.8 and 5-8); wash_slot.yaml now blends them into the passes' ramps
  - task.speed_m_s=0.25:0.35  # the passes (0.25-0.35)
  - task.first_pass_speed_m_s=0.15:0.25  # the first passes (0.15-0.25)
  - task.max_accel_m_s2=0.6:1.0  # the raster's ramps (0.6-1.0, 6-10)
  - task.max_jerk_m_s3=5:10
  - task.step_accel_m_s2=0.4:0.8  # the steps between passes
  - task.step_jerk_m_s3=4:8
  - task.turn_blend=0.5:1.0  # how much of each corner's ramps overlap
objective:
  - min:job.time.total_s  # the job's robot time (first: best.yaml is the fastest feasible)
  - min:force.std_pct  # the job's true contact force spread, % of the set point
  - min:alignment.max_pad_tilt_deg  # the job's max tilt from the plane under the pad
constraint:
  - verdict.failed<=0  # every criterion cabclean run judges (28 on the whole front) met
