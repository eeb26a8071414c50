# The default job: the built-in UR10e on its depot rail cleans the whole simulated cab front
# below the wash line (a curved front near a Class 158 cab, with headlight bulges), station by
# station and patch by patch as `cabclean plan` lays them out, at 20 N and 0.1 m/s.
#
#   cabclean run configs/cab_front.yaml
#
# Every key not given here keeps its default (see docs/configuration.md). The cab front's true
# shape is set under surface.cab_front; what the robot is told of it, under prior.*.
surface:
  kind: cab_front  # the default; named so that this file says what it runs
task:
  scope: front  # the default: every patch of the station plan; `patch` cleans task.region alone
