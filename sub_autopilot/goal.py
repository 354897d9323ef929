"""Progress of one order given as an action goal: time to go, settling, overshoot, excursion.

Pure Python (SI: rad, m, s), fed once per controller step with the references and the
measurements; the controller node turns it into the action's feedback and result
(``sub_interfaces/action/Order``).

Settling: every ordered axis has its reference at the ordered value and its measurement
inside its band for ``settle_window_s`` without a break.  Bands: 2 % of the ordered change,
at least :data:`MIN_HEADING_BAND_RAD` (0.5 deg) and :data:`MIN_DEPTH_BAND_M` (0.3048 m = 1 ft).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from sub_sim.units import wrap_angle

__all__ = [
    'GoalProgress',
    'GoalOutcome',
    'RampStop',
    'MIN_HEADING_BAND_RAD',
    'MIN_DEPTH_BAND_M',
    'DEFAULT_SETTLE_WINDOW_S',
    'CANCEL_DECEL_HEADING_RAD_S2',
    'CANCEL_DECEL_DEPTH_M_S2',
]

MIN_HEADING_BAND_RAD = math.radians(0.5)
MIN_DEPTH_BAND_M = 0.3048
DEFAULT_SETTLE_WINDOW_S = 10.0
#: Deceleration of a reference brought to rest by a cancel: the thesis's 0.3 deg/s turn stops
#: in 3 s, a 0.3 m/s (1 ft/s) depth ramp in 6 s.
CANCEL_DECEL_HEADING_RAD_S2 = math.radians(0.1)
CANCEL_DECEL_DEPTH_M_S2 = 0.05


@dataclass
class GoalOutcome:
    """What the action's result reports."""

    settled: bool
    settle_time_s: float
    heading_overshoot_rad: float
    depth_overshoot_m: float
    depth_excursion_m: float


class GoalProgress:
    """Progress of a goal accepted at ``t0`` with the vehicle at ``heading0_rad`` / ``depth0_m``.

    Parameters
    ----------
    t0 : float
        Acceptance time, s.
    heading0_rad, depth0_m : float
        Measured heading and depth at acceptance.
    heading_rad, depth_m : float or None
        Ordered values (None: the axis is not ordered).
    heading_rate_rad_s, depth_rate_m_s : float
        Ramp rates (0: a step).
    settle_window_s : float
        How long the errors must stay inside their bands, s (<= 0: the default 10 s).
    """

    def __init__(
        self,
        t0,
        heading0_rad,
        depth0_m,
        heading_rad=None,
        depth_m=None,
        heading_rate_rad_s=0.0,
        depth_rate_m_s=0.0,
        settle_window_s=DEFAULT_SETTLE_WINDOW_S,
    ):
        self.t0 = float(t0)
        self.heading_rad, self.depth_m = heading_rad, depth_m
        self.depth0_m = float(depth0_m)
        self.heading_rate = float(heading_rate_rad_s)
        self.depth_rate = float(depth_rate_m_s)
        self.window_s = float(settle_window_s) if settle_window_s and settle_window_s > 0 else DEFAULT_SETTLE_WINDOW_S
        self._dpsi = None if heading_rad is None else float(wrap_angle(heading_rad - heading0_rad))
        self._dz = None if depth_m is None else float(depth_m) - self.depth0_m
        self.band_heading = None if self._dpsi is None else max(0.02 * abs(self._dpsi), MIN_HEADING_BAND_RAD)
        self.band_depth = None if self._dz is None else max(0.02 * abs(self._dz), MIN_DEPTH_BAND_M)
        self.heading_overshoot = 0.0
        self.depth_overshoot = 0.0
        self.depth_excursion = 0.0
        self._inside_since: Optional[float] = None
        self.settled = False
        self.settle_time_s = math.nan

    def time_to_go(self, heading_ref_rad, depth_ref_m) -> float:
        """Seconds until the references reach the ordered values (0 for steps and once there)."""
        out = 0.0
        if self._dpsi is not None and self.heading_rate > 0:
            out = max(out, abs(wrap_angle(self.heading_rad - heading_ref_rad)) / self.heading_rate)
        if self._dz is not None and self.depth_rate > 0:
            out = max(out, abs(self.depth_m - depth_ref_m) / self.depth_rate)
        return out

    def update(self, t, heading_ref_rad, depth_ref_m, heading_rad, depth_m) -> bool:
        """One controller step at ``t``; True once settled (then the outcome stays as it is)."""
        if self.settled:
            return True
        inside = self.time_to_go(heading_ref_rad, depth_ref_m) <= 1e-9
        if self._dpsi is not None:
            err = float(wrap_angle(heading_rad - self.heading_rad))  # beyond the target: overshoot
            over = err * math.copysign(1.0, self._dpsi) if self._dpsi else abs(err)
            self.heading_overshoot = max(self.heading_overshoot, over)
            inside = inside and abs(err) <= self.band_heading
        if self._dz is not None:
            err = float(depth_m) - self.depth_m
            over = err * math.copysign(1.0, self._dz) if self._dz else abs(err)
            self.depth_overshoot = max(self.depth_overshoot, over)
            inside = inside and abs(err) <= self.band_depth
        else:
            self.depth_excursion = max(self.depth_excursion, abs(float(depth_m) - self.depth0_m))
        if not inside:
            self._inside_since = None
        elif self._inside_since is None:
            self._inside_since = float(t)
        if self._inside_since is not None and t - self._inside_since >= self.window_s - 1e-9:
            self.settled = True
            self.settle_time_s = self._inside_since - self.t0
        return self.settled

    def outcome(self) -> GoalOutcome:
        return GoalOutcome(
            self.settled,
            self.settle_time_s,
            max(0.0, self.heading_overshoot),
            max(0.0, self.depth_overshoot),
            self.depth_excursion,
        )


class RampStop:
    """A ramping reference brought to rest with a bounded deceleration (no rate step).

    At ``t0`` the reference is at ``ref0`` moving at ``rate0`` (signed, per s).  At ``t`` the
    rate is ``rate0 - sign * decel * (t - t0)`` until it reaches 0, at
    ``ref0 + rate0**2 / (2 decel) * sign`` (where the reference comes to rest).
    :meth:`at` gives what the controller orders each step: a ramp from the present reference
    toward that rest point at the present rate, or None once at rest.
    """

    def __init__(self, t0, ref0, rate0, decel):
        if not decel > 0:
            raise ValueError(f'decel must be > 0, got {decel!r}')
        self.t0, self.ref0, self.rate0, self.decel = float(t0), float(ref0), float(rate0), float(decel)
        self.sign = math.copysign(1.0, self.rate0)
        self.rest = self.ref0 + self.sign * self.rate0**2 / (2.0 * self.decel)

    def rate_at(self, t) -> float:
        """The reference's speed at ``t`` (>= 0)."""
        return max(0.0, abs(self.rate0) - self.decel * (float(t) - self.t0))

    def at(self, t):
        """``(rest point, speed)`` to order at ``t``, or None once the reference is at rest."""
        v = self.rate_at(t)
        return None if v <= 1e-12 else (self.rest, v)
