"""Heading and depth orders: validation and the reference generator.

Units: heading rad (NED, clockwise from north), depth ft (positive down), rates
rad/s and ft/s, times s.  Nodes convert the SI order messages at their edge.

Validation
    :func:`validate_order` returns ``None`` for a valid order or a reason
    (str) naming the offending field, its value and the allowed range.  An
    order is rejected when any number in it is NaN or infinite, the depth is
    outside the operating envelope ``[min_depth_ft, max_depth_ft]``, a ramp has
    a rate that is not > 0, or the frame is not one of ``frames``.  The
    :class:`ReferenceGenerator` keeps the previous valid order in force.

References
    Each axis is a piecewise-linear function of time.  A step order sets the
    reference to the target at its effective time; a ramp order moves it from
    the reference at that time towards the target at the ordered rate (the
    thesis's 30 deg over 100 s is one ramp order at 0.3 deg/s).  A heading
    order goes the short way round from the current reference: the target is
    unwrapped as ``ref + wrap_angle(target - ref)``, so 350 deg -> 10 deg is a
    +20 deg (starboard) change, for steps and ramps alike; an order exactly
    180 deg away turns to starboard (``wrap_angle`` maps to ``(-pi, pi]``).  The
    heading reference is kept unwrapped (continuous); compare it with a
    measured heading only through :func:`sub_sim.units.wrap_angle`.

Timing
    An order's ``t`` is the time it takes effect.  An order stamped earlier
    than the moment it is submitted (a late, or re-delivered transient-local
    order) takes effect at submission; a future-stamped order waits.  The
    references are exact functions of time, so they do not depend on how
    often they are evaluated.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from sub_sim.units import wrap_angle

__all__ = ["FRAMES", "HeadingOrder", "DepthOrder", "Envelope", "validate_order", "ReferenceGenerator",
           "OrderResult"]

#: Frames an order may be given in (``""`` = unspecified, taken as ``map_ned``).
FRAMES = ("", "map_ned")


@dataclass(frozen=True)
class HeadingOrder:
    """Ordered heading.

    Parameters
    ----------
    heading_rad : float
        Target heading, rad, any finite value (wrapped by the generator).
    ramp : bool
        False: step; True: ramp at ``rate_rad_s``.
    rate_rad_s : float
        Ramp rate, rad/s, > 0 when ``ramp``.
    t : float
        Time the order takes effect, s.
    frame_id : str
        Frame of the heading (see :data:`FRAMES`).
    """

    heading_rad: float
    ramp: bool = False
    rate_rad_s: float = 0.0
    t: float = 0.0
    frame_id: str = "map_ned"

    kind = "heading"


@dataclass(frozen=True)
class DepthOrder:
    """Ordered depth.

    Parameters
    ----------
    depth_ft : float
        Target depth, ft, positive down, inside the operating envelope.
    ramp : bool
        False: step; True: ramp at ``rate_ft_s``.
    rate_ft_s : float
        Ramp rate, ft/s, > 0 when ``ramp``.
    t : float
        Time the order takes effect, s.
    frame_id : str
        Frame of the depth (see :data:`FRAMES`).
    """

    depth_ft: float
    ramp: bool = False
    rate_ft_s: float = 0.0
    t: float = 0.0
    frame_id: str = "map_ned"

    kind = "depth"


@dataclass(frozen=True)
class Envelope:
    """Operating envelope for depth orders.

    Parameters
    ----------
    min_depth_ft, max_depth_ft : float
        Shallowest and deepest depth that may be ordered, ft (finite, min < max).
    frames : tuple of str
        Accepted ``frame_id`` values.
    """

    min_depth_ft: float = 0.0
    max_depth_ft: float = 1000.0
    frames: tuple = FRAMES

    def __post_init__(self):
        lo, hi = float(self.min_depth_ft), float(self.max_depth_ft)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"depth envelope must be finite with min < max, got [{self.min_depth_ft!r}, "
                             f"{self.max_depth_ft!r}] ft")


def _bad_number(name, value, unit):
    try:
        v = float(value)
    except (TypeError, ValueError):
        return f"{name} must be a number ({unit}), got {value!r}"
    if not math.isfinite(v):
        return f"{name} must be finite ({unit}), got {v!r}"
    return None


def validate_order(order, envelope: Envelope = Envelope()):
    """Check an order.

    Parameters
    ----------
    order : HeadingOrder or DepthOrder
    envelope : Envelope

    Returns
    -------
    str or None
        ``None`` if valid, else the reason it is rejected.
    """
    if isinstance(order, HeadingOrder):
        value = ("heading", order.heading_rad, "rad")
        rate = ("rate", order.rate_rad_s, "rad/s")
    elif isinstance(order, DepthOrder):
        value = ("depth", order.depth_ft, "ft")
        rate = ("rate", order.rate_ft_s, "ft/s")
    else:
        return f"not a HeadingOrder or DepthOrder: {order!r}"
    kind = order.kind
    for name, v, unit in (value, rate, ("t", order.t, "s")):
        r = _bad_number(f"{kind} order {name}", v, unit)
        if r:
            return r
    if order.frame_id not in envelope.frames:
        return f"{kind} order frame_id {order.frame_id!r} is unknown; expected one of {envelope.frames}"
    if order.ramp and not float(rate[1]) > 0.0:
        return f"{kind} ramp order rate must be > 0 {rate[2]}, got {float(rate[1])!r}"
    if kind == "depth":
        d = float(order.depth_ft)
        if not (envelope.min_depth_ft <= d <= envelope.max_depth_ft):
            return (f"depth order {d!r} ft is outside the operating envelope "
                    f"[{envelope.min_depth_ft}, {envelope.max_depth_ft}] ft")
    return None


@dataclass(frozen=True)
class OrderResult:
    """Outcome of :meth:`ReferenceGenerator.submit`: ``accepted`` and, if not, the ``reason``."""

    accepted: bool
    reason: str | None = None
    order: object = None


class _Axis:
    """Piecewise-linear reference: from ``v0`` at ``t0`` towards ``target`` at ``rate`` (inf: step)."""

    __slots__ = ("t0", "v0", "target", "rate")

    def __init__(self, t0, v0):
        self.t0, self.v0, self.target, self.rate = t0, v0, v0, math.inf

    def value(self, t):
        if self.rate == math.inf:
            return self.target if t >= self.t0 else self.v0
        dt = t - self.t0
        if dt <= 0.0:
            return self.v0
        span = self.target - self.v0
        step = self.rate * dt
        if step >= abs(span):
            return self.target
        return self.v0 + math.copysign(step, span)

    def slope(self, t):
        """Rate of the reference at ``t`` (units/s); 0 for a step or a finished ramp."""
        if self.rate == math.inf or t < self.t0 or self.value(t) == self.target:
            return 0.0
        return math.copysign(self.rate, self.target - self.v0)

    def set(self, t, target, rate):
        v = self.value(t)
        self.t0, self.v0, self.target, self.rate = t, v, target, rate


class ReferenceGenerator:
    """Turns validated heading and depth orders into the compensator's references.

    Parameters
    ----------
    heading_rad : float
        Initial heading reference, rad (normally the measured heading).
    depth_ft : float
        Initial depth reference, ft (normally the measured depth).
    t : float
        Initial time, s.
    envelope : Envelope
        Depth envelope and accepted frames for validation.
    """

    def __init__(self, heading_rad, depth_ft, t=0.0, envelope: Envelope = Envelope()):
        for name, v in (("heading_rad", heading_rad), ("depth_ft", depth_ft), ("t", t)):
            if not math.isfinite(float(v)):
                raise ValueError(f"ReferenceGenerator {name} must be finite, got {v!r}")
        self.envelope = envelope
        self._t = float(t)
        self._heading = _Axis(self._t, float(heading_rad))
        self._depth = _Axis(self._t, float(depth_ft))
        self._pending = []                 # (t_eff, seq, order)
        self._seq = 0
        self.active = {"heading": None, "depth": None}   # order in force per axis

    @property
    def time(self) -> float:
        """Latest time the generator was advanced to, s."""
        return self._t

    def submit(self, order, t_now=None) -> OrderResult:
        """Validate ``order``; if valid, schedule it at ``max(order.t, t_now)``.

        ``t_now`` defaults to the latest time the generator was advanced to.
        A rejected order changes nothing.
        """
        reason = validate_order(order, self.envelope)
        if reason is not None:
            return OrderResult(False, reason, order)
        now = self._t if t_now is None else float(t_now)
        if not math.isfinite(now):
            raise ValueError(f"t_now must be finite, got {t_now!r}")
        t_eff = max(float(order.t), now, self._t)
        bisect.insort(self._pending, (t_eff, self._seq, order))
        self._seq += 1
        if t_eff <= self._t:
            self._apply_due(self._t)
        return OrderResult(True, None, order)

    def _apply_due(self, t):
        while self._pending and self._pending[0][0] <= t:
            t_eff, _, order = self._pending.pop(0)
            if order.kind == "heading":
                ax = self._heading
                ref = ax.value(t_eff)
                target = ref + wrap_angle(float(order.heading_rad) - ref)
                rate = float(order.rate_rad_s) if order.ramp else math.inf
            else:
                ax = self._depth
                target = float(order.depth_ft)
                rate = float(order.rate_ft_s) if order.ramp else math.inf
            ax.set(t_eff, target, rate)
            self.active[order.kind] = order

    def advance(self, t):
        """Apply the orders due by ``t`` and return ``(heading_rad unwrapped, depth_ft)`` at ``t``.

        Time may not go backwards (``ValueError``).
        """
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"time must be finite, got {t!r}")
        if t < self._t:
            raise ValueError(f"time went backwards: {t!r} s < {self._t!r} s")
        self._apply_due(t)
        self._t = t
        return self._heading.value(t), self._depth.value(t)

    def heading(self, t=None) -> float:
        """Heading reference at ``t`` (default: now), rad, unwrapped (continuous)."""
        return self._heading.value(self._t if t is None else max(float(t), self._t))

    def depth(self, t=None) -> float:
        """Depth reference at ``t`` (default: now), ft."""
        return self._depth.value(self._t if t is None else max(float(t), self._t))

    def heading_target(self) -> float:
        """Unwrapped heading the present order leads to, rad."""
        return self._heading.target

    def depth_target(self) -> float:
        """Depth the present order leads to, ft."""
        return self._depth.target

    def rates(self, t=None):
        """``(heading rad/s, depth ft/s)`` slopes of the references at ``t`` (default now)."""
        t = self._t if t is None else float(t)
        return self._heading.slope(t), self._depth.slope(t)
