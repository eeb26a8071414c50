"""Why a trial stops early: the documented list of abort reasons, one pattern each.

Every ``abort_reason`` of ``metrics.json`` matches one of these (after a job's ``patch k (...):``
prefix). The supervisor (``planning/supervisor.py``) gives the safety monitor's, the stack
(``stack.py``) the job's, the simulator's loop (``sim/trial.py``) the world's and a real arm's
driver (``drivers/ur.py``) its own. An exception is no stop but a defect: the runner and
``hardware.py`` record it as ``error: <type>: <message>`` and let it propagate, and no pattern
here matches that. The soak (``benchmarks/soak.py``) checks every trial's reason against this
list.
"""

from __future__ import annotations

import re

INTERRUPTED = "interrupted"  # the reason of a stop asked for by Ctrl-C or SIGTERM (signals.py)
STOP_REASONS: dict[str, str] = {
    "force limit": r"force \S+ N above the limit \S+ N \(F/T, unfiltered\)",
    "sideways force (a snag)": (
        r"sideways force \S+ N above \S+ N \(F/T, unfiltered\) \(the pad snagged\)"
    ),
    "sensor gives no fresh reading": r"no fresh F/T sensor data for \S+ s",
    "torques saturated": (
        r"joint torques at their limits for \S+ s \(\S+ at \S+ N m of \S+ N m\)"
        r"(; the force then \S+ N \(F/T, unfiltered\))?"
    ),
    "joint at its position limit": r"joint \S+ at its position limit \(.*\)",
    "joint too fast": r"joint \S+ at \S+ rad/s, above robot\.max_joint_speed_rad_s = \S+",
    "contact lost": r"contact lost for over \S+ s",
    "force sensor disagrees": (
        r"the joint torques' normal force and the F/T sensor's parted by \S+ N since the "
        r"contact settled \(limit \S+ N\)"
    ),
    "wash line crossed": (
        r"the pad's upper edge crossed the wash line at a height of \S+ m \(line \S+ m\)"
    ),
    "region left": r"left the region at \(u, v\) = \(.*\) m",
    "no contact on approach": r"no contact within \S+ m of the approach start",
    "force in a free move": r"a force of \S+ N on the tool during a free move \(limit \S+ N\)",
    "no rail": r"the job needs a rail, and the robot reports none",
    INTERRUPTED: r"interrupted",
    "time budget": r"sim-time budget safety\.max_duration_s exceeded",
    "simulation diverged": (
        r"simulation diverged \(MuJoCo found and reset a bad (qpos|qvel|qacc)"
        r"( and (qpos|qvel|qacc))*\)"
    ),
    "stopped early": r"stopped before the trial finished",
    # A real arm's driver stopped it (``drivers/ur.py``, prefixed by ``hardware.DRIVER_STOP``).
    "driver stop: a late cycle": (
        r"driver stop: a control cycle came \S+ ms after the last, over the watchdog's \S+ ms"
    ),
    "driver stop: no number from the robot": (
        r"driver stop: the robot reported (joint angles|joint speeds|F/T reading) that are "
        r"not \d+ finite values"
    ),
    "driver stop: a torque not a number": (
        r"driver stop: the controller gave a torque that is not finite"
    ),
    "driver stop: the controller's watchdog not armed": (
        r"driver stop: the controller did not arm its watchdog \(setWatchdog failed\)"
    ),
    "driver stop: a torque not taken": (
        r"driver stop: the controller did not take the torque \(directTorque failed\)"
    ),
}
_PATCH_PREFIX = re.compile(r"patch \d+ \(station S\d+, row \d+, column \d+\): ")


def stop_kind(reason: str) -> str | None:
    """The name of the documented reason ``reason`` is an instance of; None if it is none."""
    bare = _PATCH_PREFIX.sub("", reason, count=1)
    for name, pattern in STOP_REASONS.items():
        if re.fullmatch(pattern, bare):
            return name
    return None


def is_interrupted(reason: str | None) -> bool:
    """Whether ``reason`` (a job's, with its patch, or a patch's) is a stop for Ctrl-C/SIGTERM."""
    return reason is not None and stop_kind(reason) == INTERRUPTED
