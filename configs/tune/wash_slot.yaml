# The Pareto front of the wash slot's robot time against force spread and pad tilt (issue 33):
# a `cabclean tune --spec` file searching the keys configs/wash_slot.yaml sets, around its
# values, under every bound of the default job. Run it on the wash slot's configuration:
#
#   cabclean tune configs/wash_slot.yaml --spec configs/tune/wash_slot.yaml --workers 1 \
#     --trials 30 --seed 33 --out runs/tune-wash-slot
#
# A trial is the whole front (36-62 s of wall time alone). Each item reads as the option of its
# list's name (--param, --objective, --constraint) takes it.
param:  # in brackets the hand-tuned values the study began from (wash_slot.yaml: trial 21's, but
  # the top row's steps at 0.5 / 5 for the cab unlike its prior)
  - task.speed_m_s=0.25:0.35  # the passes (0.3)
  - task.first_pass_speed_m_s=0.15:0.25  # the top row's first passes (0.2)
  - task.max_accel_m_s2=0.6:1.0  # the raster's ramps (0.75, 7.5)
  - task.max_jerk_m_s3=6:10
  - task.step_accel_m_s2=0.75:1.25  # the steps between passes below the top row (1.0, 10)
  - task.step_jerk_m_s3=7.5:12.5
  - task.top_row_step_accel_m_s2=0.5:0.8  # the top row's steps (0.6, 6)
  - task.top_row_step_jerk_m_s3=5:8
objective:
  - min:job.time.total_s  # the job's robot time (first: best.yaml is the fastest feasible)
  - min:force.std_pct  # the job's true contact force spread, % of the set point
  - min:alignment.max_pad_tilt_deg  # the job's max tilt from the plane under the pad
constraint:
  - verdict.failed<=0  # every criterion cabclean run judges (28 on the whole front) met
