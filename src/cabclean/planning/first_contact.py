"""A first contact adapted to the stiffness felt in its first milliseconds (Sec. 3.3; issue 32).

The approach's last millimetres are a spring's first: from the moment the filtered force
passes ``TOUCH_FRACTION`` of the contact threshold, the force's rise over the approach's own
travel since then is the stiffness the pad meets (the sponge in series with the surface and
the arm's position loop). Against the pad's own stiffness, as the robot knows it, that is a
ratio ``r`` (at least 1, at most ``MAX_RATIO``). With ``task.adaptive_contact``:

- the approach goes on at ``1 / sqrt(r)`` of its speed from the touch (an impact's force
  rises as ``v sqrt(k m)``), of the speed its ramp has reached if the touch comes in the ramp.
  It was the share of the cruise speed: a touch of the sensor's noise in the ramp stepped the
  speed up (10.7 to 25.5 mm/s in 9 ms, seed 1's trial 48 of the soak), an untold payload's
  inertia (1.2-1.5 kg) read as a push past the contact threshold, and hybrid control in free air
  drove the pad onto the surface 0.4-0.6 s later, the moment loops tilting it up to 27 deg: the
  true force passed the limit for 12-39 ms in six trials of the 300;
- the force ramp lasts ``sqrt(r)`` times as long (the force loop's natural frequency rises as
  ``sqrt(k)``);
- the force and moment loops' proportional and integral gains start at
  ``GAIN_AT_CONTACT / r`` of theirs and rise by a smoothstep to the whole of them through the
  ramp and the settle;
- a shake (the filtered moment about the pad's axes over ``SHAKE_MOMENT_NM``, where a calm
  contact of the soak stays under 0.3 N m) halves the share at once, down to ``LEAST_SHARE``,
  at most once every ``SHAKE_HOLD_S``, and caps it there for the rest of the patch, its sweep
  included. With an unmodelled payload and a delay the moment loops at their whole gains shake
  the pad whatever the force (seed 1, trial 0 of the soak: 0.6 kg and 2 ms, the moments growing
  to 1.1 N m in 0.1 s until the shoulder's torque saturates; halving the moment loops' gains
  throughout completes it).
"""

from __future__ import annotations

import math

TOUCH_FRACTION = 0.5  # the filtered force past this share of the contact threshold: a touch
FELT_AFTER_M = 1e-4  # the stiffness is read once the approach has gone this far past the touch
MAX_RATIO = 4.0  # a surface felt stiffer than this many times the pad counts as this stiff
GAIN_AT_CONTACT = 0.5  # the force and moment loops' share of their gains at contact, over r
SHAKE_MOMENT_NM = 0.4  # a filtered moment about the pad's axes over this: the pad shakes
SHAKE_HOLD_S = 0.1  # a shake halves the share at most this often
LEAST_SHARE = 0.125


class FirstContact:
    """The touch, the stiffness felt since, and what the transition makes of it."""

    def __init__(self, pad_stiffness_n_m: float, contact_threshold_n: float) -> None:
        self.pad_stiffness_n_m = pad_stiffness_n_m
        self.touch_n = TOUCH_FRACTION * contact_threshold_n
        self._touch: tuple[float, float] | None = None  # the force and travel at the touch
        self.ratio = 1.0  # the stiffness felt over the pad's
        self.ceiling = 1.0  # the share's cap since the last shake
        self._calm_from_s = -math.inf  # no shake cuts the share again before then

    @property
    def touched(self) -> bool:
        return self._touch is not None

    def felt(self, force_n: float, travel_m: float) -> None:
        """An approach step: the filtered force and the approach's travel along n."""
        if self._touch is None:
            if force_n > self.touch_n:
                self._touch = (force_n, travel_m)
            return
        force_0, travel_0 = self._touch
        if travel_m - travel_0 >= FELT_AFTER_M:
            stiffness_n_m = (force_n - force_0) / (travel_m - travel_0)
            self.ratio = min(max(stiffness_n_m / self.pad_stiffness_n_m, 1.0), MAX_RATIO)

    @property
    def speed_share(self) -> float:
        """The approach's share of its speed from the touch."""
        return 1.0 / math.sqrt(self.ratio) if self.touched else 1.0

    def ramp_s(self, force_ramp_s: float) -> float:
        """The force ramp's length."""
        return force_ramp_s * math.sqrt(self.ratio)

    def gain_share(self, progress: float, t_s: float, moment_nm: float) -> float:
        """The force and moment loops' share of their gains at ``progress`` in [0, 1] through
        the ramp and the settle (the supervisor's smoothstep of the time), at ``t_s`` with the
        filtered moment ``moment_nm`` about the pad's axes."""
        start = GAIN_AT_CONTACT / self.ratio
        share = min(start + (1.0 - start) * progress, self.ceiling)
        if moment_nm > SHAKE_MOMENT_NM and t_s >= self._calm_from_s:
            self.ceiling = share = max(0.5 * share, LEAST_SHARE)
            self._calm_from_s = t_s + SHAKE_HOLD_S
        return share
