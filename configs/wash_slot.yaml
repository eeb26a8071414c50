# The whole front inside a wash slot (issue 33): the default job (configs/cab_front.yaml) at
# the fastest settings found that meet every bound of the default job on the default cab.
# Measured 2026-12-21: 258.5 s of robot time (4.3 min, 0.90 m2/min, 54 m2/h), every criterion
# met, and every criterion on the cab unlike its prior (262.6 s) and on the plane (233.8 s) of
# BENCHMARKS; the passes' speeds and ramps from cabclean tune's fastest feasible trial
# (configs/tune/wash_slot.yaml), the steps between passes slower and blended into the passes'
# ramps, the rail riding during the transfers (BENCHMARKS.md, the wash slot).
#
#   cabclean run configs/wash_slot.yaml
#
# Every key not given here keeps its default (docs/configuration.md).
surface:
  kind: cab_front
task:
  scope: front
  speed_m_s: 0.292  # the passes (the pace slows them to edge_speed_m_s near felt edges)
  first_pass_speed_m_s: 0.185  # the first passes, under no pass felt (0.25: 4.12 deg) ...
  first_pass_rows: all  # ... or felt only across the seam (the cab unlike its prior's headlights)
  edge_lag_s: 0.012  # the lag that marks an edge, felt ...
  edge_lag_accel_m_s2: 0.05  # ... only where the reference cruises (not the tool's inertia)
  overlap: 0.1  # 9 passes per 0.76 m patch, not 10 (0.05: 8, tilting 3.7 deg)
  patch_max_height_m: 0.78  # two rows of patches instead of four: 10 transitions, not 20
  depth_allowance_m: 0.03  # the top pass and the outer passes reach the target's edges on a
  # surface 3 cm deeper than told (the cab unlike its prior leaves a 10 mm strip along the top)
  max_accel_m_s2: 0.9  # the raster's ramps, quicker at a lower jerk (tune; 1.0 / 10 tilts the
  max_jerk_m_s3: 6.0  # pad 3.53 deg)
  step_accel_m_s2: 0.5  # the steps between passes, their ramps as long as the passes' ...
  step_jerk_m_s3: 5.0
  turn_blend: 1.0  # ... and wholly overlapped with them: the corners rounded, a turn costs
  # little more than a pass's own ramps (unblended, the top row's steps at 1.0 / 10 tilt the
  # pad 4.01 deg stepping down onto the windscreen's lower edge)
  free_motion: ruckig  # free moves, transfers and lift-offs time-optimal (0.8 m/s, 4 m/s2, 40 m/s3)
  rail_overlap: true  # the rail rides during the traverse between stations
  approach_speed_m_s: 0.08
  standoff_m: 0.04
  force_ramp_s: 0.5  # 0.4 overshoots 10.2 %
  settle_s: 0.1
