"""Time-domain metrics of a run, per order, against the thesis's definitions.

Every function here takes a :class:`~sub_autopilot.analysis.run.Run` (SI: s, m,
rad) or plain arrays, and returns figures in the units the thesis reports them
in: **degrees** for heading and surfaces, **feet** for depth, seconds for time,
percent of the ordered change for errors.  The unit is in every key name
(``_deg``, ``_ft``, ``_s``, ``_pct``, ``_deg_s``) or in the ``unit`` field of a
per-order record.

Definitions (Milliken 1984, chapter 3 unless stated)
----------------------------------------------------
change
    ``target - y(t_order)`` where ``y`` is the true heading (unwrapped) or depth
    and ``target`` the ordered value.  A heading target is unwrapped in the
    direction the compensator's reference actually took: of ``value + k 360 deg``,
    the one nearest the recorded reference at the end of the order's window
    (``target_from = "reference"``), so a 180 deg turn the reference made either way
    round is judged against where it went.  Without a recorded reference, the
    short way from the reference in force (``wrap_angle``, ``"order"``); an order
    within 1 deg of 180 deg away that the record cannot resolve (no reference, or
    a ~180 deg jump in a wrapped record) goes the way the truth went (``"truth"``).
hold
    An order whose target is within 0.05 deg / 0.05 ft of the reference in
    force just before it (e.g. "keep 100 ft" during a turn) orders no change:
    its shape is ``hold``, settle/overshoot/percent errors are None, and
    ``max_deviation`` (largest ``|target - y|``) is given instead.  Holds do
    not count as "the other channel was ordered" for the cross-coupling
    figures below.
settle_s (Table 3.2, section 3.3)
    "the time required to reach and stay within 10 percent of the reference
    value": time from the order until ``|target - y|`` last leaves the band
    ``0.1 |change|`` (interpolated linearly between samples), within the
    order's window (until the next order of the same kind, or the end of the
    run).  ``None`` when the response is still outside the band at the end of
    the window (``settled`` False).  For a ramp order the time is also given
    after the end of the ramp (``settle_after_ramp_s``).
reference_time_s, settle_after_reference_s
    When the reference reaches the target, s after the order: the first recorded
    reference sample from which it stays within ``max(0.05, 0.001 |change|)`` deg/ft
    of the target to the end of the window (``reference_from = "recorded"``;
    None if it never does); without a recorded reference, 0 for a step and the
    end of the ramp for a ramp (``"order"``).  ``settle_after_reference_s`` is
    ``settle_s`` counted from then (>= 0): the settling of a shaped order.
settle_deadline_s, settle_margin_s, deadline_rate (issue 10, "Targets")
    A change must be within 10 % by ``|change| / rate + spec_time_s`` after the
    order, where ``rate`` (``deadline_rate``, deg/s or ft/s) is the smallest
    acceptable mean rate at the speed of the order (``min_rate``; default the
    tables of ``config/criteria/large_orders.yaml``), or the ordered ramp rate
    when that is slower.  ``settle_margin_s = settle_deadline_s - settle_s``
    (>= 0: met; None when not settled in the window).
mean_rate_10_90
    Mean rate of the true heading/depth over 10 % to 90 % of the change (deg/s or
    ft/s, >= 0; first crossings, interpolated); None when 90 % is not reached.
max_pitch_deg, max_depth_rate_ft_s
    Largest ``|theta|`` (deg; None when the run has no pitch record) and largest
    ``|dz/dt|`` of the true depth (ft/s, finite differences) over the window.
overshoot
    Largest travel beyond the target in the direction of the change, >= 0,
    deg or ft (section 3.3: acceptable 5 deg / 20 ft).
error_pct_spec, error_pct_end
    ``|target - y| / |change| * 100`` at ``spec_time_s`` after the order (the
    Table 3.2 settling time at the run's speed; the thesis quotes the error
    "at 200 seconds" at 20 kt, section 4.7.4) and at the end of the window.
error_end
    ``target - y`` at the end of the window, deg or ft (signed; section 3.3 asks
    for under 1 deg / 5 ft).
depth_excursion_ft (Table 3.3)
    For a heading order with no depth order inside its window: largest
    ``|z - z_held|``, where ``z_held`` is the target of the depth order in
    force (or the depth at the order time when there was none).
heading_deviation_deg (section 3.3, 3 deg)
    The same for a depth order with no heading order inside its window.
iae
    Integral of ``|reference - y|`` over the window, deg*s or ft*s; the
    reference is the recorded (ramped) compensator reference when the run has
    it, otherwise the reference rebuilt from the order (step or ramp).
surfaces
    Largest absolute deflection, largest change from the first sample (the
    trim), largest rate (finite differences of the actual deflections),
    time spent at the travel limit and at the rate limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sub_sim.units import m_to_ft, mps_to_kt, wrap_angle

from .run import OrderEvent

__all__ = [
    "SurfaceLimits",
    "settling_time",
    "overshoot",
    "error_pct",
    "iae",
    "order_windows",
    "order_metrics",
    "surface_metrics",
    "run_metrics",
    "run_speed_kt",
    "speed_at_kt",
    "reference_series",
    "SURFACES",
    "RUN_METRIC_KEYS",
    "channel_series",
    "mean_rate_10_90",
    "max_abs_rate",
    "pitch_deg",
]

#: Surface names in the order of ``Run.surfaces`` columns.
SURFACES = ("sternplane", "fairwater", "rudder")

#: Keys that ``run_metrics`` always returns (``sub-sil run --json`` prints them).
RUN_METRIC_KEYS = (
    "heading_settle_s",
    "depth_settle_s",
    "heading_error_pct_end",
    "depth_error_pct_end",
    "max_rudder_deg",
    "max_sternplane_deg",
    "max_depth_excursion_ft",
    "max_heading_deviation_deg",
    "max_pitch_deg",
    "max_depth_rate_ft_s",
)

#: Simultaneous orders closer than this (s) count as given together.
_SIMULTANEOUS_S = 1e-6

#: An order whose target is within this of the reference it starts from is a "hold"
#: (deg, ft): no change is ordered, so settle/overshoot/percent errors do not apply.
_HOLD_TOL = {"heading": 0.05, "depth": 0.05}

#: A heading order this close to 180 deg away (deg) is a tie for the analysis: the reference
#: generator starts from the measured heading (sensor noise included), which can differ from
#: the truth the analysis starts from by that much, so the short way cannot be told from the
#: order alone.  The direction is then that of the recorded reference, or of the truth.
_TIE_TOL_DEG = 1.0

#: The reference has reached the target when it is within this fraction of the change (at
#: least the hold tolerance) and stays there until the end of the order's window.  Both
#: reference generators end exactly on the target (a ramp, or a rate profile ending at rest);
#: the tolerance absorbs float round-off and unit conversion, and is reached by a shaped
#: reference ending at rest at 0.04 deg/s^2 about 3 s before the end of a 180 deg turn.
_REACH_FRAC = 0.001


@dataclass
class SurfaceLimits:
    """Actuator limits the surface metrics are measured against.

    Attributes
    ----------
    rate_deg_s : float
        Rate limit, deg/s (thesis section 3.3: 12 to 15; project default 12).
    travel_deg : tuple of 3 floats
        Travel limits [sternplane, fairwater, rudder], deg (+-40, +-20, +-40).
    rate_tol : float
        Fraction of the rate limit at which a sample counts as "at the rate limit".
    travel_tol_deg : float
        Margin below the travel limit at which a sample counts as "at the travel limit", deg.
    """

    rate_deg_s: float = 12.0
    travel_deg: tuple = (40.0, 20.0, 40.0)
    rate_tol: float = 0.02
    travel_tol_deg: float = 0.05

    @classmethod
    def from_meta(cls, meta):
        """Limits from a run's metadata ``parameters`` (dict), defaults where absent.

        Recognised keys anywhere in the (nested) parameters: ``rate_limit_deg_s``,
        ``rate_limit_rad_s``, ``travel_deg`` / ``travel_rad`` (3 values),
        ``travel_sternplane_deg``, ``travel_fairwater_deg``, ``travel_rudder_deg``.
        """
        lim = cls()
        params = (meta or {}).get("parameters") or {}
        flat = {}

        def walk(d):
            if isinstance(d, dict):
                for k, v in d.items():
                    if isinstance(v, dict):
                        walk(v)
                    else:
                        flat.setdefault(str(k), v)

        walk(params)
        try:
            if "rate_limit_deg_s" in flat:
                lim.rate_deg_s = float(flat["rate_limit_deg_s"])
            elif "rate_limit_rad_s" in flat:
                lim.rate_deg_s = math.degrees(float(flat["rate_limit_rad_s"]))
            if "travel_deg" in flat and len(flat["travel_deg"]) == 3:
                lim.travel_deg = tuple(float(x) for x in flat["travel_deg"])
            elif "travel_rad" in flat and len(flat["travel_rad"]) == 3:
                lim.travel_deg = tuple(math.degrees(float(x)) for x in flat["travel_rad"])
            tr = list(lim.travel_deg)
            for i, name in enumerate(SURFACES):
                if f"travel_{name}_deg" in flat:
                    tr[i] = float(flat[f"travel_{name}_deg"])
                elif f"travel_{name}_rad" in flat:
                    tr[i] = math.degrees(float(flat[f"travel_{name}_rad"]))
            lim.travel_deg = tuple(tr)
        except (TypeError, ValueError):
            pass  # malformed parameters: keep the defaults (reported limits are in the output)
        return lim


# --------------------------------------------------------------------------- signal metrics


def settling_time(t, y, target, change, band=0.1, t0=None):
    """Time to reach and stay within ``band * |change|`` of ``target`` (Table 3.2 definition).

    Parameters
    ----------
    t : (n,) array, s
        Sample times of the window (increasing).
    y : (n,) array
        Response, any unit (the same as ``target`` and ``change``).
    target, change : float
        Final value and size of the ordered change.
    band : float
        Fraction of ``|change|`` (0.1 = 10 %).
    t0 : float, optional
        Time of the order, s (default ``t[0]``).

    Returns
    -------
    float or None
        Seconds after ``t0``; 0 when always inside the band; ``None`` when the
        last sample is outside the band (not settled within the window).  The
        crossing is interpolated linearly between the last sample outside and
        the first sample inside.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.size == 0:
        return None
    t0 = float(t[0]) if t0 is None else float(t0)
    tol = band * abs(change)
    err = np.abs(target - y)
    outside = err > tol
    if outside[-1]:
        return None
    if not outside.any():
        return max(0.0, float(t[0]) - t0)
    k = int(np.nonzero(outside)[0][-1])  # last sample outside the band
    e0, e1 = err[k], err[k + 1]
    frac = (e0 - tol) / (e0 - e1) if e0 != e1 else 1.0
    return float(t[k] + frac * (t[k + 1] - t[k]) - t0)


def overshoot(y, target, change):
    """Largest travel of ``y`` beyond ``target`` in the direction of ``change`` (>= 0, unit of y)."""
    y = np.asarray(y, float)
    if y.size == 0 or change == 0:
        return 0.0
    return float(max(0.0, np.max((y - target) * math.copysign(1.0, change))))


def error_pct(y_value, target, change):
    """``|target - y| / |change| * 100`` (percent of the ordered change); ``None`` if change is 0."""
    if change == 0 or y_value is None:
        return None
    return float(abs(target - y_value) / abs(change) * 100.0)


def iae(t, e):
    """Integral of ``|e|`` over ``t`` by the trapezoidal rule (unit of e times s)."""
    t = np.asarray(t, float)
    e = np.abs(np.asarray(e, float))
    if t.size < 2:
        return 0.0
    return float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(t)))


def mean_rate_10_90(t, y, y0, change):
    """Mean rate of ``y`` over 10 % to 90 % of ``change`` from ``y0`` (unit of y per s, >= 0).

    ``0.8 |change| / (t90 - t10)`` where ``t10`` and ``t90`` are the first times ``y`` has
    travelled 10 % and 90 % of the change in its direction (interpolated linearly between
    samples; ``t10`` is ``t[0]`` when ``y`` starts past 10 %).  ``None`` when ``y`` does not
    reach 90 % within the samples, or ``change`` is 0.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.size == 0 or change == 0:
        return None
    frac = (y - y0) / change

    def first(level):
        k = np.nonzero(frac >= level)[0]
        if not k.size:
            return None
        k = int(k[0])
        if k == 0:
            return float(t[0])
        f0, f1 = frac[k - 1], frac[k]
        return float(t[k - 1] + (level - f0) / (f1 - f0) * (t[k] - t[k - 1]))

    t10, t90 = first(0.1), first(0.9)
    if t10 is None or t90 is None or not t90 > t10:
        return None
    return float(0.8 * abs(change) / (t90 - t10))


def max_abs_rate(t, y):
    """Largest ``|dy/dt|`` by finite differences (unit of y per s); None with < 2 samples."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    dt = np.diff(t)
    ok = dt > 0
    if not ok.any():
        return None
    return float(np.max(np.abs(np.diff(y)[ok] / dt[ok])))


# --------------------------------------------------------------------------- run helpers


def run_speed_kt(run):
    """Speed of the run, kt: ``meta['speed_kt']`` if given, else the median recorded speed."""
    s = (run.meta or {}).get("speed_kt")
    if s is not None:
        try:
            return float(s)
        except (TypeError, ValueError):
            pass
    if np.size(run.speed):
        return float(mps_to_kt(np.median(run.speed)))
    return None


def speed_at_kt(run, t_s):
    """Vehicle speed at time ``t_s``, kt.

    ``meta['speed_kt']`` when the run's recorded speed is constant (peak to peak
    under 1 kt) or absent; otherwise the recorded speed interpolated at ``t_s``
    (a speed ramp).
    """
    sp = np.asarray(run.speed, float)
    meta = run_speed_kt(run)
    if sp.size == 0 or (meta is not None and mps_to_kt(np.ptp(sp)) < 1.0):
        return meta
    return float(mps_to_kt(np.interp(t_s, np.asarray(run.t, float), sp)))


def channel_series(run, kind):
    """Truth of one channel in report units: heading deg (unwrapped) or depth ft."""
    return _series(run, kind)


def pitch_deg(run):
    """True pitch theta at ``run.t``, deg; None when the run has no pitch record."""
    p = np.asarray(getattr(run, "pitch", np.zeros(0)), float)
    if p.size == 0 or p.size != np.size(run.t):
        return None
    return np.degrees(p)


def _series(run, kind):
    """Truth of one channel in report units: heading deg (unwrapped) or depth ft."""
    if kind == "heading":
        return np.degrees(np.asarray(run.heading, float))
    return m_to_ft(np.asarray(run.depth, float))


def _value(order: OrderEvent):
    """Ordered value in report units (deg, ft)."""
    return math.degrees(order.value) if order.kind == "heading" else m_to_ft(order.value)


def _rate(order: OrderEvent):
    """Ramp rate in report units (deg/s, ft/s)."""
    return math.degrees(order.rate) if order.kind == "heading" else m_to_ft(order.rate)


def _recorded_reference(run, kind):
    """(t, reference) in report units from the controller status, or None."""
    ref = run.heading_reference if kind == "heading" else run.depth_reference
    ref = np.asarray(ref, float)
    tr = np.asarray(getattr(run, "reference_t", np.zeros(0)), float)
    tc = tr if tr.size else np.asarray(run.commands_t, float)
    if ref.size == 0 or ref.size != tc.size:
        return None
    ok = np.isfinite(ref) & np.isfinite(tc)
    if not ok.any():
        return None
    ref, tc = ref[ok], tc[ok]
    if kind == "heading":
        # Unwrap, then shift by the whole turns that put it on the truth's unwrapped branch:
        # the median of truth - reference over the record, not the first sample alone (a
        # wrapped record that starts with a 180 deg step already in it is ambiguous there).
        r = np.unwrap(ref)
        y = np.interp(tc, np.asarray(run.t, float), np.asarray(run.heading, float))
        r = r + 2.0 * math.pi * round(float(np.median(y - r)) / (2.0 * math.pi))
        return tc, np.degrees(r)
    return tc, m_to_ft(ref)


def _window_mask(tc, t0, t_end, last):
    """Samples ``tc`` inside an order's window: from ``t0`` until before the next order of
    the kind (whose first sample may already show it), or to the end of the run (``last``)."""
    m = tc >= t0 - _SIMULTANEOUS_S
    return m & ((tc <= t_end + _SIMULTANEOUS_S) if last else (tc < t_end - _SIMULTANEOUS_S))


def _heading_target(v, start, t0, t_end, last, rec, t, y):
    """Unwrapped target (deg) of a heading order to ``v`` deg, and what decided its direction.

    The target is one of ``v + k 360``:

    * ``"reference"``: the one nearest the recorded reference at the end of the window (the
      direction the reference actually took, whatever its shaping or tie-break);
    * ``"truth"``: the order is within ``_TIE_TOL_DEG`` of 180 deg away and the recorded
      reference cannot tell the way (none recorded; it jumped by ~180 deg in one sample, which a
      wrapped record cannot resolve; or it has not moved): the way the truth went;
    * ``"order"``: the short way from ``start`` (``wrap_angle``: exactly 180 deg is +180).
    """
    short = start + math.degrees(wrap_angle(math.radians(v - start)))
    if rec is not None:
        tc, r = rec
        idx = np.nonzero(_window_mask(tc, t0, t_end, last))[0]
        if idx.size:
            seg = r[max(int(idx[0]) - 1, 0) : int(idx[-1]) + 1]  # from the sample before
            jump = float(np.max(np.abs(np.diff(seg)))) if seg.size > 1 else 0.0
            r_end = float(r[idx[-1]])
            cand = v + 360.0 * round((r_end - v) / 360.0)
            if jump < 180.0 - _TIE_TOL_DEG and abs(cand - r_end) < 180.0 - _TIE_TOL_DEG:
                return cand, "reference"
    if abs(abs(short - start) - 180.0) <= _TIE_TOL_DEG:
        moved = float(np.interp(t_end, t, y) - np.interp(t0, t, y))
        if abs(moved) > _TIE_TOL_DEG:
            aim = start + math.copysign(180.0, moved)
            return v + 360.0 * round((aim - v) / 360.0), "truth"
    return short, "order"


def _reference_time(rec, t0, t_end, last, target, change, kind):
    """Seconds after ``t0`` when the recorded reference comes within the reach tolerance of
    ``target`` and stays there until the end of the window; None if it is outside at the end."""
    tc, r = rec
    m = _window_mask(tc, t0, t_end, last)
    tw, rw = tc[m], r[m]
    tol = max(_HOLD_TOL[kind], _REACH_FRAC * abs(change))
    out = np.abs(rw - target) > tol
    if out[-1]:
        return None
    if not out.any():
        return max(0.0, float(tw[0]) - t0)
    k = int(np.nonzero(out)[0][-1])
    return float(tw[k + 1]) - t0


def order_windows(run):
    """Orders with their windows and targets.

    Returns
    -------
    list of dict
        One per order, in time order, with ``order`` (OrderEvent), ``t0`` and
        ``t_end`` (s), ``start`` (reference the order starts from: the previous
        order's target, or the truth at t0 for the first order of its kind), ``y0`` (truth
        at t0), ``target`` (unwrapped, report units; for a heading, in the direction the
        recorded reference took, see :func:`_heading_target`), ``target_from``
        (``"reference"``, ``"truth"`` or ``"order"``; ``"order"`` for depth), ``ramp_end``
        (s, when the ramped reference reaches the target; t0 for a step), ``reference_time``
        (s after t0 when the reference reaches the target: from the recorded reference when
        the run has one in the window, else ``ramp_end - t0``; None when the recorded reference
        is still away from the target at the end of the window), ``reference_from``
        (``"recorded"`` or ``"order"``), ``hold`` (True when the target is within
        0.05 deg / 0.05 ft of the reference in force: no change is ordered).
    """
    t = np.asarray(run.t, float)
    if t.size == 0:
        return []
    orders = sorted(run.orders, key=lambda o: o.t)
    recs = {k: _recorded_reference(run, k) for k in ("heading", "depth") if any(o.kind == k for o in orders)}
    out = []
    last_target = {}
    for i, o in enumerate(orders):
        later = [p.t for p in orders[i + 1 :] if p.kind == o.kind and p.t > o.t + _SIMULTANEOUS_S]
        last = not later
        t_end = min(later) if later else float(t[-1])
        y = _series(run, o.kind)
        y0 = float(np.interp(o.t, t, y))
        if o.kind in last_target:
            start = last_target[o.kind]
        else:
            # The first order of its kind starts from where the vehicle is (the reference
            # generator starts from the measured value); not from the recorded reference,
            # which may already show the order if it reached the controller before its stamp.
            start = y0
        v = _value(o)
        rec = recs.get(o.kind)
        if o.kind == "heading":
            target, target_from = _heading_target(v, start, float(o.t), t_end, last, rec, t, y)
        else:
            target, target_from = v, "order"
        if o.ramp and o.rate > 0:
            ramp_end = o.t + abs(target - start) / abs(_rate(o))
        else:
            ramp_end = o.t
        last_target[o.kind] = target
        hold = abs(target - start) <= _HOLD_TOL[o.kind]
        if rec is not None and _window_mask(rec[0], float(o.t), t_end, last).any():
            ref_time = _reference_time(rec, float(o.t), t_end, last, target, target - y0, o.kind)
            ref_from = "recorded"
        else:
            ref_time, ref_from = float(ramp_end - o.t), "order"
        out.append(
            dict(
                order=o,
                t0=float(o.t),
                t_end=float(t_end),
                start=start,
                y0=y0,
                target=target,
                target_from=target_from,
                ramp_end=float(ramp_end),
                reference_time=ref_time,
                reference_from=ref_from,
                hold=hold,
            )
        )
    return out


def reference_series(run, kind, t_eval=None):
    """Reference of one channel at ``t_eval`` (default ``run.t``), report units (deg, ft).

    The recorded compensator reference when the run has one, otherwise rebuilt
    from the orders (a step jumps to the target, a ramp moves at its rate from the
    previous target); before the first order, the truth at the first sample.
    """
    t = np.asarray(run.t, float)
    te = t if t_eval is None else np.asarray(t_eval, float)
    rec = _recorded_reference(run, kind)
    if rec is not None:
        return np.interp(te, *rec)
    y = _series(run, kind)
    ref = np.full(te.shape, float(y[0]) if y.size else 0.0)
    for w in order_windows(run):
        if w["order"].kind != kind:
            continue
        m = te >= w["t0"]
        if w["ramp_end"] > w["t0"]:
            frac = np.clip((te[m] - w["t0"]) / (w["ramp_end"] - w["t0"]), 0.0, 1.0)
            ref[m] = w["start"] + frac * (w["target"] - w["start"])
        else:
            ref[m] = w["target"]
    return ref


# --------------------------------------------------------------------------- per order


def order_metrics(run, spec_time_s=None, min_rate=None):
    """Metrics of every order of ``run`` (see the module docstring for the definitions).

    Parameters
    ----------
    run : Run
    spec_time_s : float, optional
        Time after the order at which ``error_pct_spec`` is taken, s, and the settling part of
        ``settle_deadline_s``.  Default: the thesis's Table 3.2 settling time at the speed at
        the order (:func:`speed_at_kt`; interpolated,
        :func:`sub_autopilot.analysis.criteria.thesis_settle_time_s`).
    min_rate : callable, optional
        ``min_rate(kind, speed_kt)``: the smallest acceptable mean rate of a change, deg/s or
        ft/s, for ``settle_deadline_s``.  Default: the issue-10 targets of
        ``config/criteria/large_orders.yaml``
        (:func:`sub_autopilot.analysis.criteria.large_order_min_rate`).

    Returns
    -------
    list of dict
        One per order; units in the ``unit`` field (``deg`` or ``ft``) and in the key names.
    """
    from .criteria import large_order_min_rate, thesis_settle_time_s

    min_rate = min_rate or large_order_min_rate
    t = np.asarray(run.t, float)
    theta = pitch_deg(run)
    z_ft = _series(run, "depth")
    windows = order_windows(run)
    out = []
    for w in windows:
        o = w["order"]
        sp = speed_at_kt(run, w["t0"])
        if spec_time_s is not None:
            spec_s = float(spec_time_s)
        else:
            spec_s = thesis_settle_time_s(sp) if sp is not None else None
        unit = "deg" if o.kind == "heading" else "ft"
        y = _series(run, o.kind)
        m = (t >= w["t0"]) & (t <= w["t_end"])
        tw, yw = t[m], y[m]
        hold = w["hold"]
        change = 0.0 if hold else w["target"] - w["y0"]
        rec = dict(
            kind=o.kind,
            shape="hold" if hold else ("ramp" if o.ramp else "step"),
            unit=unit,
            t_s=w["t0"],
            end_s=w["t_end"],
            start=w["y0"],
            target=w["target"],
            target_from=w["target_from"],
            change=change,
            ramp_end_s=w["ramp_end"],
            rate=(_rate(o) if o.ramp else None),
            speed_kt=sp,
            spec_time_s=spec_s,
        )
        none = dict(
            settle_s=None,
            settled=False,
            settle_after_ramp_s=None,
            reference_time_s=None,
            reference_from=w["reference_from"],
            settle_after_reference_s=None,
            overshoot=None,
            overshoot_pct=None,
            error_pct_spec=None,
            error_pct_end=None,
            mean_rate_10_90=None,
            deadline_rate=None,
            settle_deadline_s=None,
            settle_margin_s=None,
        )
        rec.update(none)
        if not hold and tw.size:
            st = settling_time(tw, yw, w["target"], change, t0=w["t0"])
            rec["settle_s"] = st
            rec["settled"] = st is not None
            rec["settle_after_ramp_s"] = None if st is None or not o.ramp else max(0.0, st - (w["ramp_end"] - w["t0"]))
            rt = w["reference_time"]
            rec["reference_time_s"] = rt
            rec["settle_after_reference_s"] = None if st is None or rt is None else max(0.0, st - rt)
            rec["overshoot"] = overshoot(yw, w["target"], change)
            rec["overshoot_pct"] = (
                rec["overshoot"] / abs(change) * 100.0 if change else None
            )  # the truth already sat on the target
            if spec_s is not None and w["t0"] + spec_s <= w["t_end"] + 1e-9:
                rec["error_pct_spec"] = error_pct(float(np.interp(w["t0"] + spec_s, tw, yw)), w["target"], change)
            else:
                rec["error_pct_spec"] = None  # window shorter than the spec time
            rec["error_pct_end"] = error_pct(float(yw[-1]), w["target"], change)
            rec["mean_rate_10_90"] = mean_rate_10_90(tw, yw, w["y0"], change)
            if sp is not None and spec_s is not None:
                r_min = float(min_rate(o.kind, sp))
                if o.ramp and o.rate > 0:
                    r_min = min(r_min, abs(_rate(o)))  # a slower ramp was ordered
                rec["deadline_rate"] = r_min
                rec["settle_deadline_s"] = abs(change) / r_min + spec_s
                if st is not None:
                    rec["settle_margin_s"] = rec["settle_deadline_s"] - st
        rec["error_end"] = float(w["target"] - yw[-1]) if tw.size else None
        rec["max_deviation"] = float(np.max(np.abs(w["target"] - yw))) if (hold and tw.size) else None
        ref = reference_series(run, o.kind, tw) if tw.size else tw
        rec["iae"] = iae(tw, ref - yw)
        rec["max_pitch_deg"] = float(np.max(np.abs(theta[m]))) if theta is not None and tw.size else None
        rec["max_depth_rate_ft_s"] = max_abs_rate(tw, z_ft[m])
        # Cross-coupling: depth excursion during a course change, and vice versa.
        other = "depth" if o.kind == "heading" else "heading"
        key = "depth_excursion_ft" if o.kind == "heading" else "heading_deviation_deg"
        key_end = key.replace("_ft", "_end_ft").replace("_deg", "_end_deg")
        clash = [
            v
            for v in windows
            if v["order"].kind == other and not v["hold"] and w["t0"] - _SIMULTANEOUS_S <= v["t0"] <= w["t_end"]
        ]
        if hold or clash or not tw.size:
            rec[key] = None  # no change ordered, or the other channel changed too
            rec[key_end] = None
        else:
            held = [v for v in windows if v["order"].kind == other and v["t0"] <= w["t0"] + _SIMULTANEOUS_S]
            yo = _series(run, other)
            hold_value = held[-1]["target"] if held else float(np.interp(w["t0"], t, yo))
            dev = yo[m] - hold_value
            rec[key] = float(np.max(np.abs(dev)))
            rec[key_end] = float(abs(dev[-1]))
        out.append(rec)
    return out


# --------------------------------------------------------------------------- surfaces


def surface_metrics(run, limits=None):
    """Deflection metrics of the actual surfaces (and the commands when recorded).

    Returns
    -------
    dict
        For each surface ``s`` in ``sternplane, fairwater, rudder``:
        ``max_<s>_deg`` (largest |deflection|), ``max_<s>_t_s`` (its time),
        ``max_<s>_change_deg`` (largest |deflection - first sample|),
        ``max_<s>_rate_deg_s``, ``<s>_at_travel_limit_s``, ``<s>_at_rate_limit_s``,
        ``max_<s>_command_deg`` (None without commands); plus ``limits`` used.
    """
    lim = limits or SurfaceLimits.from_meta(run.meta)
    t = np.asarray(run.t, float)
    d = np.degrees(np.asarray(run.surfaces, float).reshape(-1, 3))
    out = {"limits": {"rate_deg_s": lim.rate_deg_s, "travel_deg": list(lim.travel_deg)}}
    cmd = np.degrees(np.asarray(run.commands, float).reshape(-1, 3))
    for i, s in enumerate(SURFACES):
        if d.shape[0] == 0:
            for k in (
                "max_%s_deg",
                "max_%s_t_s",
                "max_%s_change_deg",
                "max_%s_rate_deg_s",
                "%s_at_travel_limit_s",
                "%s_at_rate_limit_s",
            ):
                out[k % s] = None
            out[f"max_{s}_command_deg"] = None
            continue
        x = d[:, i]
        j = int(np.argmax(np.abs(x)))
        out[f"max_{s}_deg"] = float(abs(x[j]))
        out[f"max_{s}_t_s"] = float(t[j])
        out[f"max_{s}_change_deg"] = float(np.max(np.abs(x - x[0])))
        dt = np.diff(t)
        if dt.size and np.all(dt > 0):
            rate = np.diff(x) / dt
            out[f"max_{s}_rate_deg_s"] = float(np.max(np.abs(rate)))
            at_rate = np.abs(rate) >= lim.rate_deg_s * (1.0 - lim.rate_tol)
            out[f"{s}_at_rate_limit_s"] = float(np.sum(dt[at_rate]))
            at_travel = np.abs(x[1:]) >= lim.travel_deg[i] - lim.travel_tol_deg
            out[f"{s}_at_travel_limit_s"] = float(np.sum(dt[at_travel]))
        else:
            out[f"max_{s}_rate_deg_s"] = None
            out[f"{s}_at_rate_limit_s"] = None
            out[f"{s}_at_travel_limit_s"] = None
        out[f"max_{s}_command_deg"] = float(np.max(np.abs(cmd[:, i]))) if cmd.shape[0] else None
    return out


# --------------------------------------------------------------------------- the run


def _worst(values, key=max):
    vals = [v for v in values if v is not None]
    return key(vals) if vals else None


def _slowest(values):
    """Smallest value, or None when there is none or any is None (an order that did not do it)."""
    vals = list(values)
    return None if not vals or any(v is None for v in vals) else min(vals)


def run_metrics(run, spec_time_s=None, limits=None, min_rate=None):
    """Headline metrics of a run (degrees, feet, seconds, percent) plus the per-order detail.

    The always-present keys (:data:`RUN_METRIC_KEYS`) summarise the worst order of
    each kind:

    * ``heading_settle_s`` / ``depth_settle_s``: largest settling time over the
      orders of that kind, s; ``None`` if there is no such order or one did not
      settle (then ``heading_settled`` / ``depth_settled`` is False).
    * ``heading_error_pct_end`` / ``depth_error_pct_end``: largest error at the end
      of an order's window, % of the change.
    * ``max_rudder_deg`` / ``max_sternplane_deg``: largest |actual deflection|, deg.
    * ``max_depth_excursion_ft``: largest depth excursion during a course change
      (heading orders without a depth order in their window), ft; ``None`` when
      no heading order qualifies (e.g. simultaneous steps).
    * ``max_heading_deviation_deg``: the same for depth changes, deg.

    Also: ``speed_kt``, ``spec_time_s``, overshoots (``heading_overshoot_deg``,
    ``depth_overshoot_ft``), errors at the spec time, IAE, every surface metric of
    :func:`surface_metrics`, ``orders`` (list of per-order dicts), ``duration_s``, and

    * ``max_pitch_deg``: largest ``|theta|`` over the run, deg (None without a pitch record);
    * ``max_depth_rate_ft_s``: largest ``|dz/dt|`` of the true depth over the run, ft/s;
    * ``heading_mean_rate_deg_s`` / ``depth_mean_rate_ft_s``: the slowest ``mean_rate_10_90``
      of the (non-hold) orders of that kind; None when one did not reach 90 % of its change;
    * ``heading_settle_margin_s`` / ``depth_settle_margin_s``: the smallest ``settle_margin_s``
      (negative: a deadline missed); None when one did not settle.

    ``min_rate`` is passed to :func:`order_metrics`.
    """
    per = order_metrics(run, spec_time_s=spec_time_s, min_rate=min_rate)
    out = {
        "speed_kt": run_speed_kt(run),
        "spec_time_s": (spec_time_s if spec_time_s is not None else _worst(r["spec_time_s"] for r in per)),
        "duration_s": float(run.t[-1] - run.t[0]) if np.size(run.t) > 1 else 0.0,
    }
    for kind, unit in (("heading", "deg"), ("depth", "ft")):
        rs = [r for r in per if r["kind"] == kind and r["shape"] != "hold"]
        holds = [r for r in per if r["kind"] == kind and r["shape"] == "hold"]
        out[f"n_{kind}_orders"] = len(rs)
        out[f"n_{kind}_holds"] = len(holds)
        out[f"{kind}_hold_max_deviation_{unit}"] = _worst(r["max_deviation"] for r in holds)
        settles = [r["settle_s"] for r in rs]
        out[f"{kind}_settled"] = bool(rs) and all(s is not None for s in settles)
        out[f"{kind}_settle_s"] = _worst(settles) if out[f"{kind}_settled"] else None
        out[f"{kind}_error_pct_end"] = _worst(r["error_pct_end"] for r in rs)
        out[f"{kind}_error_pct_spec"] = _worst(r["error_pct_spec"] for r in rs)
        out[f"{kind}_overshoot_{unit}"] = _worst(r["overshoot"] for r in rs)
        out[f"{kind}_iae_{unit}_s"] = _worst(r["iae"] for r in rs)
        out[f"{kind}_mean_rate_{unit}_s"] = _slowest(r["mean_rate_10_90"] for r in rs)
        out[f"{kind}_settle_margin_s"] = _slowest(r["settle_margin_s"] for r in rs)
    theta = pitch_deg(run)
    out["max_pitch_deg"] = float(np.max(np.abs(theta))) if theta is not None else None
    out["max_depth_rate_ft_s"] = max_abs_rate(run.t, _series(run, "depth"))
    out["max_depth_excursion_ft"] = _worst(r.get("depth_excursion_ft") for r in per)
    out["max_heading_deviation_deg"] = _worst(r.get("heading_deviation_deg") for r in per)
    out.update(surface_metrics(run, limits))
    out["orders"] = per
    return out
