# The single patch as a UR e-Series controller would run it: 500 Hz control (its RTDE rate),
# the physics still at 1 ms with the torque held between control steps, and the moment loop
# retuned once so that it also holds with a 4 ms delay on the sensing and on the actuation
# each (8 ms round trip; BENCHMARKS.md, the control rate). With the default gains the 500 Hz
# trial meets every single-patch bound up to 2 ms each way.
#
#   cabclean run configs/ur10e_500hz.yaml --set faults.delay_s=0.004
surface:
  kind: cab_front
task:
  scope: patch
control:
  rate_hz: 500
  moment_kp: 200  # default 350: at 4 ms each way the wrist oscillates at first contact
  moment_ki: 800  # default 1500
  moment_kd: 18  # default 25
