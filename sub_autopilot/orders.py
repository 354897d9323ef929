"""Heading and depth orders: validation and the reference generator.

Units: heading rad (NED, clockwise from north), depth ft (positive down), rates
rad/s and ft/s, accelerations rad/s^2 and ft/s^2, times s.  Nodes convert the
SI order messages at their edge.

Validation
    :func:`validate_order` returns ``None`` for a valid order or a reason
    (str) naming the offending field, its value and the allowed range.  An
    order is rejected when any number in it is NaN or infinite, the heading is
    outside ``[-2 pi, 2 pi]`` rad, the depth is outside the operating envelope
    ``[min_depth_ft, max_depth_ft]``, a ramp has a rate that is not > 0, a step
    has a negative rate (a step's rate is not used; 0 means "not given", the
    message default), the frame is not one of ``frames``, or (given the
    submission time) it is stamped more than ``max_future_s`` ahead.  The
    :class:`ReferenceGenerator` also rejects an order that would wait beyond
    ``max_pending`` future orders already queued; nothing is dropped silently.
    A rejected order keeps the previous valid order in force.

Order modes
    ``thesis`` (``shaping=None``): each axis is a piecewise-linear function of
    time.  A step order sets the reference to the target at its effective
    time; a ramp order moves it from the reference at that time towards the
    target at the ordered rate (the thesis's 30 deg over 100 s is one ramp
    order at 0.3 deg/s).  This reproduces the thesis's figures.

    ``shaped`` (``shaping=Shaping(...)``): each axis follows the time-optimal
    rate- and acceleration-limited path (a trapezoidal or triangular rate
    profile) from its present value and rate to the target, ending at rest.
    The rate is continuous and the acceleration bounded, so no step ever
    reaches the compensator.  A step order cruises at the rate limit, a ramp
    order at ``min(ordered rate, rate limit)``.  A new order, a change of the
    limits (:meth:`ReferenceGenerator.set_shaping`) or a halt replans from the
    present value *and* rate.  When the present rate would carry the reference
    past the target, it brakes at the acceleration limit, reverses, and comes
    back, without overshooting the final target.  A rate above a lowered limit
    is first brought down to it at the acceleration limit.  Each plan is a
    handful of constant-acceleration segments in closed form, so the reference
    is an exact function of time between replans.

Heading: the short way round
    A heading order goes the short way round from the present reference: the
    target is unwrapped as ``ref + wrap_angle(target - ref)``, so 350 deg -> 10
    deg is a +20 deg (starboard) change, for steps and ramps alike.  An order
    exactly 180 deg away: in the ``thesis`` mode it turns to starboard
    (``wrap_angle`` maps to ``(-pi, pi]``); in the ``shaped`` mode it
    continues in the direction the reference is already turning, and from
    rest turns to starboard (positive).  "Exactly" means within
    :data:`HALF_TURN_TIE_RAD` of 180 deg.  The heading reference is kept
    unwrapped (continuous); compare it with a measured heading only through
    :func:`sub_sim.units.wrap_angle`.

Timing
    An order's ``t`` is the time it takes effect.  An order stamped earlier
    than the moment it is submitted (a late, or re-delivered transient-local
    order) takes effect at submission; a future-stamped order waits (at most
    ``max_future_s`` ahead, at most ``max_pending`` of them).  The references
    are exact functions of time, so they do not depend on how often they are
    evaluated.
"""

from __future__ import annotations

import bisect
import math
import os
from dataclasses import dataclass

from sub_sim.units import rad, wrap_angle

__all__ = [
    "FRAMES",
    "MAX_HEADING_RAD",
    "HALF_TURN_TIE_RAD",
    "HeadingOrder",
    "DepthOrder",
    "Envelope",
    "validate_order",
    "recheck_orders",
    "ReferenceGenerator",
    "OrderResult",
    "Shaping",
    "ShapingTable",
    "load_shaping_table",
    "default_shaping_path",
]

#: Frames an order may be given in (``""`` = unspecified, taken as ``map_ned``).
FRAMES = ("", "map_ned")

#: Largest accepted ``|heading|`` of an order, rad (one turn either way: any heading, in either
#: convention, 0..2 pi or -pi..pi, fits; 1e9 rad does not).
MAX_HEADING_RAD = 2.0 * math.pi

#: A shaped heading change within this of 180 deg (rad) is a tie, broken by the present turn
#: direction (starboard from rest).
HALF_TURN_TIE_RAD = 1e-9


@dataclass(frozen=True)
class HeadingOrder:
    """Ordered heading.

    Parameters
    ----------
    heading_rad : float
        Target heading, rad, finite, in ``[-2 pi, 2 pi]`` (wrapped by the generator).
    ramp : bool
        False: step; True: ramp at ``rate_rad_s``.
    rate_rad_s : float
        Ramp rate, rad/s, > 0 when ``ramp``; >= 0 on a step (not used).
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
        Ramp rate, ft/s, > 0 when ``ramp``; >= 0 on a step (not used).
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
    """Operating envelope for orders.

    Parameters
    ----------
    min_depth_ft, max_depth_ft : float
        Shallowest and deepest depth that may be ordered, ft (finite, min < max).
    frames : tuple of str
        Accepted ``frame_id`` values.
    max_future_s : float
        Largest lead of an order's stamp over its submission time, s (finite, > 0; default 1 h).
    max_pending : int
        Most future orders one :class:`ReferenceGenerator` keeps waiting (>= 1).
    """

    min_depth_ft: float = 0.0
    max_depth_ft: float = 1000.0
    frames: tuple = FRAMES
    max_future_s: float = 3600.0
    max_pending: int = 16

    def __post_init__(self):
        lo, hi = float(self.min_depth_ft), float(self.max_depth_ft)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(
                f"depth envelope must be finite with min < max, got [{self.min_depth_ft!r}, {self.max_depth_ft!r}] ft"
            )
        if _bad_number("max_future_s", self.max_future_s, "s") or not float(self.max_future_s) > 0.0:
            raise ValueError(f"Envelope max_future_s must be a finite number > 0 (s), got {self.max_future_s!r}")
        if isinstance(self.max_pending, bool) or not isinstance(self.max_pending, int) or self.max_pending < 1:
            raise ValueError(f"Envelope max_pending must be an integer >= 1, got {self.max_pending!r}")


def _bad_number(name, value, unit):
    try:
        v = float(value)
    except (TypeError, ValueError):
        return f"{name} must be a number ({unit}), got {value!r}"
    if not math.isfinite(v):
        return f"{name} must be finite ({unit}), got {v!r}"
    return None


def validate_order(order, envelope: Envelope = Envelope(), t_now=None):
    """Check an order.

    Parameters
    ----------
    order : HeadingOrder or DepthOrder
    envelope : Envelope
    t_now : float, optional
        Submission time, s.  Given, an order stamped more than ``envelope.max_future_s`` after
        it is rejected.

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
    if not order.ramp and float(rate[1]) < 0.0:
        return (
            f"{kind} step order rate must be >= 0 {rate[2]} (a step does not use it; 0: not given), "
            f"got {float(rate[1])!r}"
        )
    if kind == "depth":
        d = float(order.depth_ft)
        if not (envelope.min_depth_ft <= d <= envelope.max_depth_ft):
            return (
                f"depth order {d!r} ft is outside the operating envelope "
                f"[{envelope.min_depth_ft}, {envelope.max_depth_ft}] ft"
            )
    else:
        h = float(order.heading_rad)
        if not (-MAX_HEADING_RAD <= h <= MAX_HEADING_RAD):
            return f"heading order {h!r} rad is outside [-2 pi, 2 pi] = [{-MAX_HEADING_RAD!r}, {MAX_HEADING_RAD!r}] rad"
    if t_now is not None and float(order.t) - float(t_now) > envelope.max_future_s:
        return (
            f"{kind} order t {float(order.t)!r} s is more than max_future_s {envelope.max_future_s!r} s "
            f"after its submission at {float(t_now)!r} s"
        )
    return None


def recheck_orders(orders, envelope: Envelope):
    """Check orders accepted earlier against a new ``envelope`` (e.g. a lowered ``max_depth``).

    Returns ``(kept, rejected)``: the orders still valid, in their order, and an
    :class:`OrderResult` (``accepted`` False, the reason) for each one now outside.  The stamp
    bound (``max_future_s``) is not re-applied: it was checked at submission.
    """
    kept, rejected = [], []
    for o in orders:
        reason = validate_order(o, envelope)
        if reason is None:
            kept.append(o)
        else:
            rejected.append(OrderResult(False, f"{o.kind} order waiting for t = {float(o.t)!r} s: {reason}", o))
    return kept, rejected


@dataclass(frozen=True)
class OrderResult:
    """Outcome of :meth:`ReferenceGenerator.submit`: ``accepted`` and, if not, the ``reason``."""

    accepted: bool
    reason: str | None = None
    order: object = None


# ---------------------------------------------------------------------------------------------
# Shaping limits and their speed table (config/shaping.yaml)

_SHAPING_UNITS = (
    ("turn_rate_rad_s", "rad/s"),
    ("turn_accel_rad_s2", "rad/s^2"),
    ("depth_rate_ft_s", "ft/s"),
    ("depth_accel_ft_s2", "ft/s^2"),
)


@dataclass(frozen=True)
class Shaping:
    """Limits of the shaped references at one speed.

    Parameters
    ----------
    turn_rate_rad_s, turn_accel_rad_s2 : float
        Largest heading-reference rate (rad/s) and acceleration (rad/s^2), finite, > 0.
    depth_rate_ft_s, depth_accel_ft_s2 : float
        Largest depth-reference rate (ft/s) and acceleration (ft/s^2), finite, > 0.
    """

    turn_rate_rad_s: float
    turn_accel_rad_s2: float
    depth_rate_ft_s: float
    depth_accel_ft_s2: float

    def __post_init__(self):
        a, b, c, d = self.turn_rate_rad_s, self.turn_accel_rad_s2, self.depth_rate_ft_s, self.depth_accel_ft_s2
        if (
            type(a) is float
            and type(b) is float
            and type(c) is float
            and type(d) is float  # fast path
            and 0.0 < a < math.inf
            and 0.0 < b < math.inf
            and 0.0 < c < math.inf
            and 0.0 < d < math.inf
        ):
            return
        for name, unit in _SHAPING_UNITS:
            v = getattr(self, name)
            try:
                ok = not isinstance(v, bool) and math.isfinite(float(v)) and float(v) > 0.0
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"Shaping {name} must be a finite number > 0 ({unit}), got {v!r}")
            object.__setattr__(self, name, float(v))


def _shaping_unchecked(a, b, c, d, _new=object.__new__, _set=object.__setattr__):
    """A :class:`Shaping` of values known to be valid (interpolated between valid rows): no checks."""
    s = _new(Shaping)
    _set(s, "turn_rate_rad_s", a)
    _set(s, "turn_accel_rad_s2", b)
    _set(s, "depth_rate_ft_s", c)
    _set(s, "depth_accel_ft_s2", d)
    return s


#: shaping.yaml row keys -> (Shaping field, unit conversion at load)
_TABLE_KEYS = {
    "turn_rate_deg_s": ("turn_rate_rad_s", rad),
    "turn_accel_deg_s2": ("turn_accel_rad_s2", rad),
    "depth_rate_ft_s": ("depth_rate_ft_s", float),
    "depth_accel_ft_s2": ("depth_accel_ft_s2", float),
}


class ShapingTable:
    """Shaping limits against speed: linear in speed between rows, clamped outside.

    Parameters
    ----------
    speeds_kt : sequence of float
        Row speeds, kt, finite, strictly increasing.
    rows : sequence of Shaping
        Limits at each speed.
    source : str
        Where the table came from (file name), for messages.
    """

    #: Defaults of the shaped mode's other settings (``config/shaping.yaml`` documents them).
    DEFAULT_PREVIEW_S = {"rudder": 20.0, "sternplane": 10.0}
    DEFAULT_ERROR_LIMITS = (math.radians(20.0), 50.0)
    DEFAULT_INTEGRATOR_BAND = (math.radians(0.5), 2.0)

    def __init__(
        self,
        speeds_kt,
        rows,
        source="<table>",
        rudder_preview_s=None,
        sternplane_preview_s=None,
        error_limits=None,
        integrator_band=None,
    ):
        speeds = [float(s) for s in speeds_kt]
        rows = list(rows)
        if not speeds or len(speeds) != len(rows):
            raise ValueError(
                f"{source}: a shaping table needs one Shaping per speed, got {len(speeds)} speeds and {len(rows)} rows"
            )
        if not all(math.isfinite(s) for s in speeds) or any(b <= a for a, b in zip(speeds, speeds[1:])):
            raise ValueError(f"{source}: shaping table speeds must be finite and strictly increasing, got {speeds}")
        if not all(isinstance(r, Shaping) for r in rows):
            raise ValueError(f"{source}: shaping table rows must be Shaping")
        self.speeds_kt = tuple(speeds)
        self.rows = tuple(rows)
        self.source = source
        pre = self.DEFAULT_PREVIEW_S
        self.rudder_preview_s = float(pre["rudder"] if rudder_preview_s is None else rudder_preview_s)
        self.sternplane_preview_s = float(pre["sternplane"] if sternplane_preview_s is None else sternplane_preview_s)
        for name, v in (
            ("rudder_preview_s", self.rudder_preview_s),
            ("sternplane_preview_s", self.sternplane_preview_s),
        ):
            if not (math.isfinite(v) and 0.0 <= v <= 600.0):
                raise ValueError(f"{source}: {name} must be in [0, 600] s, got {v!r}")
        lim = self.DEFAULT_ERROR_LIMITS if error_limits is None else tuple(float(x) for x in error_limits)
        if len(lim) != 2 or not all(math.isfinite(x) and x > 0.0 for x in lim):
            raise ValueError(f"{source}: error limits must be two finite numbers > 0 (rad, ft), got {error_limits!r}")
        #: Error limits of the shaped mode ``(heading rad, depth ft)``: a safety net.
        self.error_limits = lim
        band = self.DEFAULT_INTEGRATOR_BAND if integrator_band is None else tuple(float(x) for x in integrator_band)
        if len(band) != 2 or not all(math.isfinite(x) and x > 0.0 for x in band):
            raise ValueError(
                f"{source}: integrator band must be two finite numbers > 0 (rad, ft), got {integrator_band!r}"
            )
        #: The integrators integrate only while the error is within ``(heading rad, depth ft)``.
        self.integrator_band = band
        self._last = (None, None)

    def at(self, speed_kt) -> Shaping:
        """Limits at ``speed_kt`` (kt): linear between rows, the end row outside them."""
        last_speed, last = self._last
        if speed_kt == last_speed:
            return last
        s = float(speed_kt)
        if not math.isfinite(s):
            raise ValueError(f"ShapingTable.at: speed must be finite (kt), got {speed_kt!r}")
        sp, rows = self.speeds_kt, self.rows
        if s <= sp[0]:
            out = rows[0]
        elif s >= sp[-1]:
            out = rows[-1]
        else:
            i = bisect.bisect_right(sp, s)
            w = (s - sp[i - 1]) / (sp[i] - sp[i - 1])
            a, b = rows[i - 1], rows[i]
            out = _shaping_unchecked(
                a.turn_rate_rad_s + w * (b.turn_rate_rad_s - a.turn_rate_rad_s),
                a.turn_accel_rad_s2 + w * (b.turn_accel_rad_s2 - a.turn_accel_rad_s2),
                a.depth_rate_ft_s + w * (b.depth_rate_ft_s - a.depth_rate_ft_s),
                a.depth_accel_ft_s2 + w * (b.depth_accel_ft_s2 - a.depth_accel_ft_s2),
            )
        self._last = (speed_kt, out)
        return out

    def __repr__(self):
        return f"ShapingTable({self.source!r}, speeds_kt={self.speeds_kt})"


def default_shaping_path() -> str:
    """``shaping.yaml`` beside the design records' directory (:func:`sub_autopilot.design.records.config_dir`)."""
    from .design.records import config_dir  # noqa: PLC0415

    return os.path.join(os.path.dirname(config_dir()), "shaping.yaml")


def load_shaping_table(path=None) -> ShapingTable:
    """Load a shaping table (default: :func:`default_shaping_path`, ``config/shaping.yaml``).

    The file lists ``rows:``, each with ``speed_kt`` and the limits in ``deg/s``, ``deg/s^2``,
    ``ft/s`` and ``ft/s^2`` (keys ``turn_rate_deg_s``, ``turn_accel_deg_s2``, ``depth_rate_ft_s``,
    ``depth_accel_ft_s2``); they are converted to rad at load.  A missing, malformed or invalid
    file raises ``ValueError`` with a one-line message naming the file, the row and the key.
    """
    import yaml  # noqa: PLC0415

    path = default_shaping_path() if path is None else os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ValueError(f"shaping table {path}: cannot read it ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or type(exc).__name__
        raise ValueError(f"shaping table {path}: not valid YAML ({what}{where})") from None
    if not isinstance(data, dict):
        raise ValueError(f"shaping table {path}: expected a mapping with 'rows', got {type(data).__name__}")
    unknown = sorted(set(data) - {"rows", "feedforward_preview_s", "error_limits", "integrator_band"})
    if unknown:
        raise ValueError(
            f"shaping table {path}: unknown key(s) {unknown}; expected 'rows', "
            f"'feedforward_preview_s', 'error_limits', 'integrator_band'"
        )
    settings = {}
    for key, fields in (
        ("feedforward_preview_s", {"rudder": ("rudder_preview_s", 1.0), "sternplane": ("sternplane_preview_s", 1.0)}),
        ("error_limits", {"heading_deg": ("heading", math.pi / 180.0), "depth_ft": ("depth", 1.0)}),
        ("integrator_band", {"heading_deg": ("band_heading", math.pi / 180.0), "depth_ft": ("band_depth", 1.0)}),
    ):
        sec = data.get(key)
        if sec is None:
            continue
        if not isinstance(sec, dict) or set(sec) != set(fields):
            raise ValueError(
                f"shaping table {path}: {key} must be a mapping with exactly {sorted(fields)}, got {sec!r}"
            )
        for f, (name, conv) in fields.items():
            v = sec[f]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)) or v < 0:
                raise ValueError(f"shaping table {path}: {key}.{f} must be a finite number >= 0, got {v!r}")
            settings[name] = float(v) * conv
    raw = data.get("rows")
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"shaping table {path}: 'rows' must be a non-empty list")
    speeds, rows = [], []
    for i, row in enumerate(raw):
        where = f"shaping table {path}: rows[{i}]"
        if not isinstance(row, dict):
            raise ValueError(f"{where} must be a mapping, got {row!r}")
        need = {"speed_kt", *_TABLE_KEYS}
        missing, extra = sorted(need - set(row)), sorted(set(row) - need)
        if missing or extra:
            raise ValueError(
                f"{where}: "
                + "; ".join(
                    ([f"missing key(s) {missing}"] if missing else []) + ([f"unknown key(s) {extra}"] if extra else [])
                )
            )
        vals = {}
        for key in ("speed_kt", *_TABLE_KEYS):
            v = row[key]
            try:
                ok = not isinstance(v, bool) and isinstance(v, (int, float)) and 0.0 < float(v) < math.inf
            except OverflowError:
                ok = False
            if not ok:
                raise ValueError(f"{where}.{key} must be a finite number > 0, got {v!r}")
            vals[key] = float(v)
        speeds.append(vals["speed_kt"])
        rows.append(Shaping(**{name: float(conv(vals[key])) for key, (name, conv) in _TABLE_KEYS.items()}))
    if any(b <= a for a, b in zip(speeds, speeds[1:])):
        raise ValueError(f"shaping table {path}: speed_kt must be strictly increasing down the rows, got {speeds}")
    lim = (settings["heading"], settings["depth"]) if "heading" in settings else None
    band = (settings["band_heading"], settings["band_depth"]) if "band_heading" in settings else None
    try:
        return ShapingTable(
            speeds,
            rows,
            source=path,
            rudder_preview_s=settings.get("rudder_preview_s"),
            sternplane_preview_s=settings.get("sternplane_preview_s"),
            error_limits=lim,
            integrator_band=band,
        )
    except ValueError as exc:
        raise ValueError(f"shaping table {exc}") from None


# ---------------------------------------------------------------------------------------------
# Reference axes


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

    def reach_time(self):
        """Time the reference reaches (reached) the target, s."""
        if self.rate == math.inf:
            return self.t0
        return self.t0 + abs(self.target - self.v0) / self.rate


def _toward(d, v, vmax, amax, sa):
    """Segments ``[(duration, accel)]`` over distance ``d >= 0`` from rate ``v`` to rest.

    Normalized: the target lies ahead; ``sa`` (+-1) turns the accelerations back into the real
    direction.  ``v < 0`` (moving away) accelerates through zero towards the target.  Assumes
    the braking distance fits: ``v <= 0`` or ``v^2 / (2 amax) <= d`` (up to rounding).
    """
    a = sa * amax
    if v > vmax:  # above the limit: down to it, cruise, brake
        d2 = d - v * v / (2.0 * amax)
        return [((v - vmax) / amax, -a), (d2 / vmax if d2 > 0.0 else 0.0, 0.0), (vmax / amax, -a)]
    vp2 = amax * d + 0.5 * v * v  # peak rate of the triangle
    if vp2 > vmax * vmax:  # trapezoid
        d2 = d - (2.0 * vmax * vmax - v * v) / (2.0 * amax)
        return [((vmax - v) / amax, a), (d2 / vmax if d2 > 0.0 else 0.0, 0.0), (vmax / amax, -a)]
    vp = math.sqrt(vp2)
    if vp < v:
        vp = v
    return [((vp - v) / amax, a), (vp / amax, -a)]


def _profile(d, v, vmax, amax):
    """Time-optimal segments ``[(duration, accel)]`` that move ``d`` from rate ``v`` and end at rest.

    ``|rate| <= max(|v|, vmax)`` and ``|accel| <= amax`` throughout; the rate stays continuous.
    Segments may have zero duration.
    """
    if d >= 0.0:
        s = 1.0
    else:
        s, d, v = -1.0, -d, -v  # normalized: the target is ahead (d >= 0)
    if v > 0.0 and v * v > 2.0 * amax * d * (1.0 + 1e-12):  # cannot stop in time: brake past, come back
        return [(v / amax, -s * amax)] + _toward(v * v / (2.0 * amax) - d, 0.0, vmax, amax, -s)
    return _toward(d, v, vmax, amax, s)


class _ShapedAxis:
    """Rate- and acceleration-limited reference: constant-acceleration segments.

    ``segs[i] = (t_i, x_i, v_i, a_i)``: from ``t_i`` the value is ``x_i + v_i dt + a_i dt^2 / 2``;
    from ``t_end`` the reference rests on ``target``.
    """

    __slots__ = ("segs", "t_end", "target", "ordered", "vlim", "alim")

    def __init__(self, t0, v0, vlim, alim):
        self.target, self.ordered, self.vlim, self.alim = v0, math.inf, vlim, alim
        self.segs, self.t_end = [(t0, v0, 0.0, 0.0)], t0

    def value(self, t):
        return self.state(t)[0]

    def state(self, t):
        """``(value, rate, accel)`` at ``t``."""
        if t >= self.t_end:
            return self.target, 0.0, 0.0
        segs = self.segs
        i = len(segs) - 1
        while i and t < segs[i][0]:
            i -= 1
        t0, x, v, a = segs[i]
        dt = t - t0
        if dt <= 0.0:
            return x, v, a
        return x + dt * (v + 0.5 * a * dt), v + a * dt, a

    def slope(self, t):
        return self.state(t)[1]

    def reach_time(self):
        return self.t_end

    def _build(self, t, x, v):
        segs = []
        add = segs.append
        for T, a in _profile(self.target - x, v, min(self.ordered, self.vlim), self.alim):
            if T > 0.0:  # each segment's start state from the previous one, closed form
                add((t, x, v, a))
                x += T * (v + 0.5 * a * T)
                v += a * T
                t += T
        self.segs, self.t_end = (segs or [(t, x, 0.0, 0.0)]), t

    def set(self, t, target, ordered, x, v):
        """Plan from ``(x, v)`` at ``t`` to ``target`` with cruise rate ``min(ordered, vlim)``."""
        self.target, self.ordered = target, ordered
        self._build(t, x, v)

    def relimit(self, t, vlim, alim):
        """New limits; replan from the present state unless at rest on the target."""
        self.vlim, self.alim = vlim, alim
        if t < self.t_end:
            x, v, _ = self.state(t)
            self._build(t, x, v)

    def halt(self, t):
        """Brake to rest at the acceleration limit; the stopping point becomes the target."""
        x, v, _ = self.state(t)
        if v == 0.0:
            self.target, self.segs, self.t_end = x, [(t, x, 0.0, 0.0)], t
            return
        T = abs(v) / self.alim
        a = -math.copysign(self.alim, v)
        self.target = x + T * (v + 0.5 * a * T)
        self.segs, self.t_end = [(t, x, v, a)], t + T


# ---------------------------------------------------------------------------------------------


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
        Depth envelope, accepted frames and queue bounds for validation.
    shaping : Shaping or None
        ``None``: the ``thesis`` order mode (piecewise-linear references, steps jump);
        a :class:`Shaping`: the ``shaped`` mode with these limits (see the module text).
    """

    def __init__(self, heading_rad, depth_ft, t=0.0, envelope: Envelope = Envelope(), shaping=None):
        for name, v in (("heading_rad", heading_rad), ("depth_ft", depth_ft), ("t", t)):
            if not math.isfinite(float(v)):
                raise ValueError(f"ReferenceGenerator {name} must be finite, got {v!r}")
        if shaping is not None and not isinstance(shaping, Shaping):
            raise ValueError(f"ReferenceGenerator shaping must be None (thesis mode) or a Shaping, got {shaping!r}")
        self.envelope = envelope
        self._t = float(t)
        self._shaping = shaping
        if shaping is None:
            self._heading = _Axis(self._t, float(heading_rad))
            self._depth = _Axis(self._t, float(depth_ft))
        else:
            self._heading = _ShapedAxis(self._t, float(heading_rad), shaping.turn_rate_rad_s, shaping.turn_accel_rad_s2)
            self._depth = _ShapedAxis(self._t, float(depth_ft), shaping.depth_rate_ft_s, shaping.depth_accel_ft_s2)
        self._pending = []  # (t_eff, seq, order)
        self._seq = 0
        self._apply_due = self._apply_due_thesis if shaping is None else self._apply_due_shaped
        self.active = {"heading": None, "depth": None}  # order in force per axis

    @property
    def time(self) -> float:
        """Latest time the generator was advanced to, s."""
        return self._t

    @property
    def mode(self) -> str:
        """``"thesis"`` or ``"shaped"``."""
        return "thesis" if self._shaping is None else "shaped"

    @property
    def shaping(self):
        """The :class:`Shaping` in use (``None`` in the thesis mode)."""
        return self._shaping

    @property
    def pending(self) -> int:
        """Number of accepted orders waiting for their time."""
        return len(self._pending)

    def submit(self, order, t_now=None) -> OrderResult:
        """Validate ``order``; if valid, schedule it at ``max(order.t, t_now)``.

        ``t_now`` (the submission time) defaults to the latest time the generator was advanced
        to.  An order that would wait while ``envelope.max_pending`` orders already wait is
        rejected.  A rejected order changes nothing.
        """
        now = self._t if t_now is None else float(t_now)
        if not math.isfinite(now):
            raise ValueError(f"t_now must be finite, got {t_now!r}")
        reason = validate_order(order, self.envelope, now)
        if reason is not None:
            return OrderResult(False, reason, order)
        t_eff = max(float(order.t), now, self._t)
        if t_eff > self._t and len(self._pending) >= self.envelope.max_pending:
            return OrderResult(
                False,
                f"{order.kind} order for t = {t_eff!r} s rejected: "
                f"{len(self._pending)} orders already wait (max_pending "
                f"{self.envelope.max_pending})",
                order,
            )
        bisect.insort(self._pending, (t_eff, self._seq, order))
        self._seq += 1
        if t_eff <= self._t:
            self._apply_due(self._t)
        return OrderResult(True, None, order)

    def set_envelope(self, envelope: Envelope):
        """Validate orders against ``envelope`` from now on, and check the orders still waiting
        for their time against it again (:func:`recheck_orders`): those now outside are dropped.

        Returns the :class:`OrderResult` of each dropped order (its reason).  The orders in
        force are the caller's to re-check (:attr:`active`): what replaces a rejected order in
        force (e.g. holding the present depth) is a decision of the autopilot, not of the queue.
        """
        if not isinstance(envelope, Envelope):
            raise ValueError(f"set_envelope: envelope must be an Envelope, got {envelope!r}")
        self.envelope = envelope
        kept, rejected = recheck_orders([o for _, _, o in self._pending], envelope)
        keep = {id(o) for o in kept}
        self._pending = [item for item in self._pending if id(item[2]) in keep]
        return rejected

    def _apply_due_thesis(self, t):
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

    def _apply_due_shaped(self, t):
        while self._pending and self._pending[0][0] <= t:
            t_eff, _, order = self._pending.pop(0)
            if order.kind == "heading":
                ax = self._heading
                x, v, _ = ax.state(t_eff)
                change = wrap_angle(float(order.heading_rad) - x)
                if abs(change) >= math.pi - HALF_TURN_TIE_RAD:  # 180 deg: keep turning; from rest, starboard
                    change = -math.pi if v < 0.0 else math.pi
                target = x + change
                rate = float(order.rate_rad_s) if order.ramp else math.inf
            else:
                ax = self._depth
                x, v, _ = ax.state(t_eff)
                target = float(order.depth_ft)
                rate = float(order.rate_ft_s) if order.ramp else math.inf
            ax.set(t_eff, target, rate, x, v)
            self.active[order.kind] = order

    def _to(self, t):
        """Check ``t``, apply the orders due by it, make it the present time."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"time must be finite, got {t!r}")
        if t < self._t:
            raise ValueError(f"time went backwards: {t!r} s < {self._t!r} s")
        self._apply_due(t)
        self._t = t
        return t

    def advance(self, t):
        """Apply the orders due by ``t`` and return ``(heading_rad unwrapped, depth_ft)`` at ``t``.

        Time may not go backwards (``ValueError``).
        """
        t = self._to(t)
        return self._heading.value(t), self._depth.value(t)

    def advance_shaped(self, t):
        """Shaped mode: :meth:`advance` and :meth:`rates` in one call (the autopilot's period):
        ``(heading_rad unwrapped, depth_ft, heading rad/s, depth ft/s)`` at ``t``."""
        t = self._to(t)
        h, hr, _ = self._heading.state(t)
        z, zr, _ = self._depth.state(t)
        return h, z, hr, zr

    def set_shaping(self, t, shaping):
        """Use the limits ``shaping`` from ``t`` on (shaped mode only; e.g. at a new speed).

        Applies the orders due by ``t`` first.  An axis whose limits differ from those in use is
        replanned from its present value and rate (a rate above a lowered limit is brought down
        at the acceleration limit); an axis at rest on its target just takes the new limits.
        """
        if self._shaping is None:
            raise ValueError("set_shaping: this generator is in the thesis order mode (shaping=None)")
        if not isinstance(shaping, Shaping):
            raise ValueError(f"set_shaping: shaping must be a Shaping, got {shaping!r}")
        t = self._to(t)
        old = self._shaping
        if shaping is old:
            return
        self._shaping = shaping
        if shaping.turn_rate_rad_s != old.turn_rate_rad_s or shaping.turn_accel_rad_s2 != old.turn_accel_rad_s2:
            self._heading.relimit(t, shaping.turn_rate_rad_s, shaping.turn_accel_rad_s2)
        if shaping.depth_rate_ft_s != old.depth_rate_ft_s or shaping.depth_accel_ft_s2 != old.depth_accel_ft_s2:
            self._depth.relimit(t, shaping.depth_rate_ft_s, shaping.depth_accel_ft_s2)

    def halt(self, t, kind=None):
        """Bring the ``kind`` axis (``"heading"``, ``"depth"``; ``None``: both) to rest from ``t``.

        Shaped mode: braking at the acceleration limit from the present rate; the stopping point
        becomes the target.  Thesis mode: the reference stops where it is.  The halted axis has
        no order in force (``active[kind] = None``); orders still waiting for their time are kept.
        """
        if kind not in (None, "heading", "depth"):
            raise ValueError(f"halt: kind must be 'heading', 'depth' or None, got {kind!r}")
        t = self._to(t)
        for k in ("heading", "depth") if kind is None else (kind,):
            ax = self._heading if k == "heading" else self._depth
            if self._shaping is None:
                ax.set(t, ax.value(t), math.inf)
            else:
                ax.halt(t)
            self.active[k] = None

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
        """``(heading rad/s, depth ft/s)`` slopes of the references at ``t`` (default now).

        A ``t`` ahead of now gives the rates of the plan in force (orders still waiting for
        their time are not included), e.g. for a feedforward preview.
        """
        t = self._t if t is None else float(t)
        return self._heading.slope(t), self._depth.slope(t)

    def accels(self, t=None):
        """``(heading rad/s^2, depth ft/s^2)`` accelerations of the references at ``t`` (default now).

        In the thesis mode the references are piecewise linear and this is ``(0.0, 0.0)`` (a
        thesis step is a jump, which has no finite acceleration).  A ``t`` ahead of now: as
        :meth:`rates`.
        """
        if self._shaping is None:
            return 0.0, 0.0
        t = self._t if t is None else float(t)
        return self._heading.state(t)[2], self._depth.state(t)[2]

    def heading_at_rest(self, t) -> bool:
        """True when the heading reference is at rest on its target from ``t`` on (the plan in force)."""
        return t >= self._heading.reach_time()

    def heading_motion(self, t):
        """``(rate rad/s, accel rad/s^2)`` of the heading reference at ``t`` (shaped mode; a ``t``
        ahead of now: the plan in force, as :meth:`rates`).  One call for the turn feedforward."""
        if self._shaping is None:
            return self._heading.slope(float(t)), 0.0
        _, v, a = self._heading.state(float(t))
        return v, a

    def target_reached_time(self, kind) -> float:
        """Time (s) the ``kind`` reference reaches, or reached, the target of the order in force.

        Orders still waiting for their time are not included.  The analysis counts settling
        from it.
        """
        if kind == "heading":
            return self._heading.reach_time()
        if kind == "depth":
            return self._depth.reach_time()
        raise ValueError(f"target_reached_time: kind must be 'heading' or 'depth', got {kind!r}")

    def time_to_go(self, t=None):
        """``(heading s, depth s)`` until the references reach their targets (0 when there), from ``t``."""
        t = self._t if t is None else float(t)
        return max(self._heading.reach_time() - t, 0.0), max(self._depth.reach_time() - t, 0.0)

    def reached(self, t=None):
        """``(heading, depth)``: whether each reference is on its target at ``t`` (default now)."""
        t = self._t if t is None else float(t)
        return t >= self._heading.reach_time(), t >= self._depth.reach_time()
