"""Replay a recorded run through the controller core and compare the commands.

:func:`replay_run` builds :class:`sub_autopilot.autopilot.Autopilot` from the
parameters stored in the run's metadata (or from explicit overrides, e.g. other
gains), feeds it, at every recorded command time ``t_k``,

* the orders whose stamp is ``<= t_k`` (submitted at ``t_k``, as the order
  topics deliver them: reliable, transient-local),
* the latest recorded measurement stamped ``<= t_k`` (``/sub/measurement``;
  without one, the truth of ``/sub/state``, exact only without sensor noise),
* the latest actual deflections stamped ``<= t_k`` (``/sub/surfaces/actual``),

and compares its command with the recorded ``/sub/surfaces/command`` at ``t_k``.
In a lockstep run the controller saw exactly these inputs, so the largest
difference is zero (to rounding); anything else is a regression in the core or a
difference in the parameters.  A controller restarted in the middle of the run
(fault scenarios) is not reproduced (its estimator restart is not in the bag).

Units: commands compared in degrees; inputs converted from SI (m, m/s) to the
core's ft and kt with :mod:`sub_sim.units`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sub_sim.units import m_to_ft, mps_to_kt

from .metrics import SURFACES

__all__ = ["ReplayError", "ReplayResult", "autopilot_from_parameters", "replay_run"]

_EPS_S = 1e-9


class ReplayError(ValueError):
    """The run does not carry what a replay needs (the message says what is missing)."""


@dataclass
class ReplayResult:
    """Recorded and recomputed commands at the recorded command times.

    Attributes
    ----------
    t : (k,) s
    recorded, replayed : (k, 3) rad, [sternplane, fairwater, rudder]
    max_diff_deg : float
        Largest |replayed - recorded| over all surfaces and times, deg.
    max_diff_by_surface_deg : dict
    t_max_diff_s : float
        Time of the largest difference, s.
    parameters : dict
        What the autopilot was built with.
    warnings : list of str
    """

    t: np.ndarray
    recorded: np.ndarray
    replayed: np.ndarray
    max_diff_deg: float
    max_diff_by_surface_deg: dict
    t_max_diff_s: float
    parameters: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    modes: dict = field(default_factory=dict)

    def summary(self):
        """Plain dict (no arrays) for JSON."""
        return {"n_steps": int(self.t.size), "max_diff_deg": self.max_diff_deg,
                "max_diff_by_surface_deg": self.max_diff_by_surface_deg,
                "t_max_diff_s": self.t_max_diff_s, "parameters": self.parameters,
                "modes_s": self.modes, "warnings": self.warnings}

    def text(self):
        """Human-readable summary."""
        lines = [f"replayed {self.t.size} controller steps "
                 f"({self.t[0]:.2f} .. {self.t[-1]:.2f} s)" if self.t.size else "no steps",
                 f"largest command difference: {self.max_diff_deg:.3g} deg at "
                 f"{self.t_max_diff_s:.2f} s"]
        for s, v in self.max_diff_by_surface_deg.items():
            lines.append(f"  {s}: {v:.3g} deg")
        lines.append("parameters: " + ", ".join(f"{k}={v}" for k, v in self.parameters.items()))
        return "\n".join(lines)


def _flat(d, out=None):
    out = {} if out is None else out
    if isinstance(d, dict):
        for k, v in d.items():
            if isinstance(v, dict):
                _flat(v, out)
            else:
                out.setdefault(str(k), v)
    return out


def _controller_params(meta):
    """The controller's parameters from run metadata: the ``controller`` (or
    ``controller_node`` / ``ros__parameters``) section of ``meta['parameters']`` first,
    then the rest of the parameters, then top-level metadata keys (batch runs)."""
    params = (meta or {}).get("parameters") or {}
    merged = {}
    if isinstance(params, dict):
        for key in ("controller", "controller_node", "/controller", "/sub/controller"):
            sec = params.get(key)
            if isinstance(sec, dict):
                _flat(sec.get("ros__parameters", sec), merged)
        _flat(params, merged)
    for k, v in (meta or {}).items():
        if k not in ("parameters",) and not isinstance(v, (dict, list)):
            merged.setdefault(k, v)
    return merged


def autopilot_from_parameters(meta, schedule=None, overrides=None):
    """Build the :class:`~sub_autopilot.autopilot.Autopilot` a run used.

    Recognised parameters (any nesting in ``meta['parameters']``; defaults are the
    autopilot's): ``period_s`` (or ``control_period_s``), ``measurement_timeout_s``,
    ``safe_state``, ``estimator_input``, ``schedule`` / ``schedule_file`` (a schedule
    YAML or record list; default the shipped default schedule),
    ``heading_error_limit_deg`` + ``depth_error_limit_ft`` (fixed error limits; default
    the thesis's speed-dependent ones), ``rate_limit_deg_s`` / ``rate_limit_rad_s``,
    ``lag_rad_s``, ``min_depth_ft`` / ``max_depth_ft``.

    Parameters
    ----------
    meta : dict
        ``Run.meta``.
    schedule : GainSchedule, optional
        Use these gains instead of the recorded ones (study a run with other gains).
    overrides : dict, optional
        Parameters that replace the recorded ones.

    Returns
    -------
    (Autopilot, dict)
        The autopilot and the parameters it was built with.
    """
    from ..autopilot import Autopilot
    from ..orders import Envelope
    from ..schedule import GainSchedule

    p = _controller_params(meta)
    p.update(overrides or {})
    used = {}
    kw = {}
    period = p.get("period_s", p.get("control_period_s", 0.1))
    used["period_s"] = float(period)
    for k in ("measurement_timeout_s", "lag_rad_s"):
        if k in p:
            kw[k] = float(p[k])
            used[k] = kw[k]
    for k in ("safe_state", "estimator_input"):
        if k in p:
            kw[k] = str(p[k])
            used[k] = kw[k]
    if "rate_limit_rad_s" in p:
        kw["rate_limit_rad_s"] = float(p["rate_limit_rad_s"])
    elif "rate_limit_deg_s" in p:
        kw["rate_limit_rad_s"] = math.radians(float(p["rate_limit_deg_s"]))
    if "rate_limit_rad_s" in kw:
        used["rate_limit_deg_s"] = math.degrees(kw["rate_limit_rad_s"])
    if "heading_error_limit_deg" in p and "depth_error_limit_ft" in p:
        kw["error_limits"] = (math.radians(float(p["heading_error_limit_deg"])),
                              float(p["depth_error_limit_ft"]))
        used["error_limits"] = (float(p["heading_error_limit_deg"]), float(p["depth_error_limit_ft"]))
    if "min_depth_ft" in p or "max_depth_ft" in p:
        kw["envelope"] = Envelope(min_depth_ft=float(p.get("min_depth_ft", 0.0)),
                                  max_depth_ft=float(p.get("max_depth_ft", 1000.0)))
        used["envelope_ft"] = (kw["envelope"].min_depth_ft, kw["envelope"].max_depth_ft)
    if schedule is None:
        path = p.get("schedule") or p.get("schedule_file") or p.get("schedule_path")
        if path:
            try:
                schedule = GainSchedule.from_records(str(path))
                used["schedule"] = str(path)
            except (OSError, ValueError, KeyError) as e:
                raise ReplayError(f"cannot load the recorded gain schedule {path!r}: {e}") from e
        else:
            schedule = GainSchedule.default()
            used["schedule"] = "default"
    else:
        used["schedule"] = "given"
    try:
        ap = Autopilot(schedule, period_s=used["period_s"], **kw)
    except (TypeError, ValueError) as e:
        raise ReplayError(f"the recorded parameters do not build an Autopilot: {e}") from e
    return ap, used


def _orders_for_replay(run):
    """All orders seen on the topics (valid and rejected), as the core's order objects."""
    from ..orders import DepthOrder, HeadingOrder
    raw = [(o.t, o.kind, o.value, o.ramp, o.rate) for o in run.orders]
    for d in (run.meta or {}).get("rejected_orders", []):
        raw.append((d["t"], d["kind"], d["value"], d["ramp"], d["rate"]))
    out = []
    for t, kind, value, ramp, rate in sorted(raw, key=lambda r: r[0]):
        if kind == "heading":
            out.append(HeadingOrder(heading_rad=value, ramp=ramp, rate_rad_s=rate, t=t))
        else:
            out.append(DepthOrder(depth_ft=m_to_ft(value), ramp=ramp, rate_ft_s=m_to_ft(rate), t=t))
    return out


def replay_run(run, schedule=None, overrides=None):
    """Run the controller core again on a run's recorded inputs (see the module docstring).

    Parameters
    ----------
    run : Run
        From :func:`~sub_autopilot.analysis.bag.read_bag` (or the batch runner).
    schedule, overrides
        See :func:`autopilot_from_parameters`.

    Returns
    -------
    ReplayResult

    Raises
    ------
    ReplayError
        No recorded commands, or no measurements at all.
    """
    from ..autopilot import Measurement

    warnings = []
    tc = np.asarray(run.commands_t, float)
    rec = np.asarray(run.commands, float).reshape(-1, 3)
    if tc.size == 0 or rec.shape[0] != tc.size:
        raise ReplayError("the run has no recorded commands (/sub/surfaces/command) to compare with")
    ok = np.all(np.isfinite(rec), axis=1)
    if not ok.all():
        warnings.append(f"{int((~ok).sum())} recorded commands are not finite (dead controller or "
                        "injected fault); they are not compared")
    tm = np.asarray(run.measurements_t, float)
    ym = np.asarray(run.measurements, float).reshape(-1, 3)
    if tm.size == 0:
        if np.size(run.t) == 0:
            raise ReplayError("the run has no measurements and no truth to replay")
        warnings.append("no recorded measurements (/sub/measurement): the truth is used, exact "
                        "only without sensor noise")
        tm = np.asarray(run.t, float)
        ym = np.column_stack([np.asarray(run.heading, float), np.asarray(run.depth, float),
                              np.asarray(run.speed, float)])
    ta = np.asarray(run.surfaces_actual_t, float)
    ya = np.asarray(run.surfaces_actual, float).reshape(-1, 3)
    if ta.size == 0:
        ta = np.asarray(run.t, float)
        ya = np.asarray(run.surfaces, float).reshape(-1, 3)
    faults = [f for f in (run.meta or {}).get("faults", []) or []]
    if any("restart" in str(f).lower() for f in faults) or "kill" in str(
            (run.meta or {}).get("scenario", "")):
        warnings.append("the run had a controller restart; the replay does not reproduce it")

    ap, used = autopilot_from_parameters(run.meta, schedule, overrides)
    orders = _orders_for_replay(run)
    out = np.full_like(rec, np.nan)
    modes = {}
    oi = 0
    for k, t in enumerate(tc):
        while oi < len(orders) and orders[oi].t <= t + _EPS_S:
            ap.submit(orders[oi], float(t))
            oi += 1
        j = int(np.searchsorted(tm, t + _EPS_S, side="right")) - 1
        m = None
        if j >= 0:
            m = Measurement(t=float(tm[j]), heading_rad=float(ym[j, 0]),
                            depth_ft=float(m_to_ft(ym[j, 1])), speed_kt=float(mps_to_kt(ym[j, 2])))
        i = int(np.searchsorted(ta, t + _EPS_S, side="right")) - 1
        d = ya[i] if i >= 0 else None
        u, st = ap.step(float(t), m, d)
        out[k] = u
        modes[st.mode] = modes.get(st.mode, 0) + 1
    diff = np.abs(np.degrees(out - rec))
    diff[~ok] = 0.0
    by = {s: float(np.max(diff[:, i])) for i, s in enumerate(SURFACES)}
    kmax = int(np.unravel_index(np.argmax(diff), diff.shape)[0])
    return ReplayResult(t=tc, recorded=rec, replayed=out, max_diff_deg=float(diff.max()),
                        max_diff_by_surface_deg=by, t_max_diff_s=float(tc[kmax]),
                        parameters=used, warnings=warnings,
                        modes={k: v * used["period_s"] for k, v in modes.items()})
