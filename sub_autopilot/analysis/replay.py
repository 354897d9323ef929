"""Replay a recorded run through the controller core and compare the commands.

:func:`replay_run` builds :class:`sub_autopilot.autopilot.Autopilot` from the
parameters stored in the run's metadata (or from explicit overrides, e.g. other
gains), feeds it, at every recorded command time ``t_k``,

* the orders whose stamp is ``<= t_k`` (submitted before the step at ``t_k`` with
  the time of the previous step, as ``controller_node`` does),
* the latest recorded measurement stamped ``<= t_k`` (``/sub/measurement``;
  without one, the truth of ``/sub/state``, exact only without sensor noise),
* the latest actual deflections stamped ``<= t_k`` (``/sub/surfaces/actual``),

and compares its command with the recorded ``/sub/surfaces/command`` at ``t_k``.
In a lockstep run the controller saw exactly these inputs, so the largest
difference is zero (to rounding); anything else is a regression in the core or a
difference in the parameters.

The parameters are the run description's (``/sub/run_info`` or the ``sub_autopilot_run``
record: what the nodes reported through their parameter services at activation).  Run-time
changes of the controller's parameters during the run, recorded on ``/parameter_events``
(:func:`parameter_changes`), are applied at their times as ``controller_node`` applies them:
a change stamped ``s`` takes effect from the first step after ``s`` (:data:`REPLAYED_CHANGES`;
a change of the depth envelope re-checks the orders waiting, and the hold of the present depth
it may cause is among the accepted orders the bag holds).  A controller restarted in the middle of the run
(fault scenarios) is not reproduced (its estimator restart is not in the bag).

Units: commands compared in degrees; inputs converted from SI (m, m/s) to the
core's ft and kt with :mod:`sub_sim.units`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field

import numpy as np

from sub_sim.units import m_to_ft, mps_to_kt

from ..errors import ReplayError
from .metrics import SURFACES

__all__ = [
    "ReplayError",
    "ReplayResult",
    "autopilot_from_parameters",
    "replay_run",
    "load_schedule",
    "parameter_changes",
    "REPLAYED_CHANGES",
]

#: Run-time controller parameters whose changes the replay applies to the core, as
#: ``controller_node.apply_runtime`` does (``lockstep_resend_s`` is the node's, not the core's).
REPLAYED_CHANGES = {
    "safe_state": lambda ap, v: setattr(ap, "safe_state", str(v)),
    "measurement_timeout_s": lambda ap, v: setattr(ap, "measurement_timeout_s", float(v)),
    "lockstep_resend_s": lambda ap, v: None,
    # The depth envelope: the core re-checks the orders waiting (Autopilot.set_envelope); the
    # hold of the present depth that replaced an order in force now outside it is an order the
    # controller accepted, so it is in the bag's /sub/orders/accepted and replayed with them.
    "min_depth_m": lambda ap, v: ap.set_envelope(dataclasses.replace(ap.envelope, min_depth_ft=m_to_ft(float(v)))),
    "max_depth_m": lambda ap, v: ap.set_envelope(dataclasses.replace(ap.envelope, max_depth_ft=m_to_ft(float(v)))),
}

_EPS_S = 1e-9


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
        return {
            "n_steps": int(self.t.size),
            "max_diff_deg": self.max_diff_deg,
            "max_diff_by_surface_deg": self.max_diff_by_surface_deg,
            "t_max_diff_s": self.t_max_diff_s,
            "parameters": self.parameters,
            "modes_s": self.modes,
            "warnings": self.warnings,
        }

    def text(self):
        """Human-readable summary."""
        lines = [
            f"replayed {self.t.size} controller steps ({self.t[0]:.2f} .. {self.t[-1]:.2f} s)"
            if self.t.size
            else "no steps",
            f"largest command difference: {self.max_diff_deg:.3g} deg at {self.t_max_diff_s:.2f} s",
        ]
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

    The parameters are those of the controller node (``sub_autopilot/nodes/controller.py``,
    SI as in its ``ros__parameters``), searched in a ``controller`` / ``controller_node``
    section of ``meta['parameters']`` first, then anywhere in it, then in the top level of
    ``meta`` (batch runs): ``period_s``, ``schedule`` (a name of
    :data:`sub_autopilot.schedule.SCHEDULES` or a path; absent = ``plant``), ``order_mode``
    (absent = ``shaped``), ``error_limit_speed_kt``,
    ``error_limit_heading_high_rad``, ``error_limit_depth_high_m``,
    ``error_limit_heading_low_rad``, ``error_limit_depth_low_m`` (the node's high/low
    limits switched at ``error_limit_speed_kt``; absent = the thesis's 10 deg / 10 ft at
    15 kt and above, 5 deg / 4 ft below), ``measurement_timeout_s``, ``safe_state``,
    ``estimator_input``, ``min_depth_m``, ``max_depth_m``.

    Parameters
    ----------
    meta : dict
        ``Run.meta``.
    schedule : GainSchedule, optional
        Use these gains instead of the recorded ones (study a run with other gains).
    overrides : dict, optional
        Parameters that replace the recorded ones (same names).

    Returns
    -------
    (Autopilot, dict)
        The autopilot and the parameters it was built with.
    """
    from sub_sim.units import m_to_ft as _m2ft

    from ..autopilot import Autopilot
    from ..orders import Envelope

    p = _controller_params(meta)
    p.update(overrides or {})
    used = {}
    kw = {}
    legacy = "schedule" not in p and "schedule_files" in p
    used["period_s"] = float(p.get("period_s", 0.1))
    kw["order_mode"] = used["order_mode"] = str(p.get("order_mode", "thesis" if legacy else "shaped"))
    if "measurement_timeout_s" in p:
        kw["measurement_timeout_s"] = used["measurement_timeout_s"] = float(p["measurement_timeout_s"])
    for k in ("safe_state", "estimator_input"):
        if k in p:
            kw[k] = used[k] = str(p[k])
    lim_keys = (
        "error_limit_speed_kt",
        "error_limit_heading_high_rad",
        "error_limit_depth_high_m",
        "error_limit_heading_low_rad",
        "error_limit_depth_low_m",
    )
    if any(k in p for k in lim_keys) and kw["order_mode"] == "thesis":
        s_kt = float(p.get("error_limit_speed_kt", 15.0))
        hi = (
            float(p.get("error_limit_heading_high_rad", math.radians(10.0))),
            float(_m2ft(float(p.get("error_limit_depth_high_m", 10.0 * 0.3048)))),
        )
        lo = (
            float(p.get("error_limit_heading_low_rad", math.radians(5.0))),
            float(_m2ft(float(p.get("error_limit_depth_low_m", 4.0 * 0.3048)))),
        )

        def limits(speed_kt, _s=s_kt, _hi=hi, _lo=lo):
            return _hi if speed_kt >= _s else _lo

        kw["error_limits"] = limits
        used["error_limits"] = {
            "switch_kt": s_kt,
            "high_deg_ft": (math.degrees(hi[0]), hi[1]),
            "low_deg_ft": (math.degrees(lo[0]), lo[1]),
        }
    if "min_depth_m" in p or "max_depth_m" in p:
        kw["envelope"] = Envelope(
            min_depth_ft=float(_m2ft(float(p.get("min_depth_m", 0.0)))),
            max_depth_ft=float(_m2ft(float(p.get("max_depth_m", 304.8)))),
        )
        used["envelope_ft"] = (kw["envelope"].min_depth_ft, kw["envelope"].max_depth_ft)
    if schedule is None:
        from ..schedule import load_schedule as load_named

        if legacy:
            files = p.get("schedule_files") or []
            if isinstance(files, str):
                files = [files]
            files = [str(f) for f in files if f]
            try:
                schedule = load_schedule(files) if files else load_named("plant-noint")
            except (OSError, ValueError, KeyError) as e:
                raise ReplayError(f"cannot load the recorded gain schedule {files or 'plant-noint'}: {e}") from e
            used["schedule"] = files or "plant-noint"
        else:
            name = str(p.get("schedule") or "plant")
            try:
                schedule = load_named(name)
            except ValueError as e:
                raise ReplayError(f"cannot load the recorded gain schedule: {e}") from e
            used["schedule"] = name
    else:
        used["schedule"] = "given"
    try:
        ap = Autopilot(schedule, period_s=used["period_s"], **kw)
    except (TypeError, ValueError) as e:
        raise ReplayError(f"the recorded parameters do not build an Autopilot: {e}") from e
    return ap, used


def load_schedule(files):
    """A GainSchedule from design record files, or from one schedule file (``records: [...]``)."""
    from ..design.records import resolve_design_path
    from ..schedule import GainSchedule

    # Names as the controller node reads them: a path, else a file of config/designs.
    files = [resolve_design_path(str(f)) for f in files]
    return GainSchedule.from_records(files)


def _recorded_faults(meta, period_s):
    """The controller's injected topic faults of a graph run (its ``faults`` parameter), or None."""
    params = (meta or {}).get("parameters") or {}
    sec = params.get("controller") if isinstance(params, dict) else None
    text = sec.get("faults") if isinstance(sec, dict) else None
    if not text or not isinstance(text, str):
        return None
    from ..sil.faults import FaultInjector, faults_from_yaml

    try:
        faults = faults_from_yaml(text)
    except ValueError as e:
        raise ReplayError(f"the recorded controller faults parameter is malformed: {e}") from e
    return FaultInjector(faults, period_s) if faults else None


_PARAMETER_TYPES = {  # rcl_interfaces/msg/ParameterType -> the ParameterValue field
    1: "bool_value",
    2: "integer_value",
    3: "double_value",
    4: "string_value",
    5: "byte_array_value",
    6: "bool_array_value",
    7: "integer_array_value",
    8: "double_array_value",
    9: "string_array_value",
}


def parameter_changes(path, node="controller", t_origin_s=0.0):
    """``[(t_s, name, value)]``: the run-time changes of ``node``'s parameters recorded on
    ``/parameter_events`` in the bag ``path``, in time order (``t_s``: the event's stamp, the
    node's own clock, minus ``t_origin_s``).  Empty for a bag without that topic."""
    from .. import bagio, graph

    topic = graph.PARAMETER_EVENTS.name
    bc = bagio.scan(path, {topic})
    out = []
    for _, ev in bc.messages.get(topic, []):
        if str(ev.node).lstrip("/") != node:
            continue
        t = ev.stamp.sec + ev.stamp.nanosec * 1e-9 - float(t_origin_s)
        for p in ev.changed_parameters:
            field = _PARAMETER_TYPES.get(int(p.value.type))
            if field is not None:
                value = getattr(p.value, field)
                out.append((t, str(p.name), list(value) if isinstance(value, (list, tuple, bytes)) else value))
    return sorted(out, key=lambda c: c[0])


def _core_time(t, period_s):
    """``k * period_s`` when ``t`` is the k-th period to the nanosecond (as the controller node
    converts its stamps, ``sub_autopilot.stamps.stamp_time_s``), else ``t``."""
    ns = int(round(t * 1e9))
    pns = int(round(period_s * 1e9))
    k, rem = divmod(ns, pns)
    return k * period_s if rem == 0 else t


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


def replay_run(run, schedule=None, overrides=None, parameters=None, changes=None):
    """Run the controller core again on a run's recorded inputs (see the module docstring).

    Parameters
    ----------
    run : Run
        From :func:`~sub_autopilot.analysis.bag.read_bag` (or the batch runner).
    schedule, overrides
        See :func:`autopilot_from_parameters`.
    parameters : dict, optional
        The nodes' parameters (``{node: {name: value}}``, as ``config/params/*.yaml`` or a
        run description's ``parameters``) to use instead of the recorded ones.  Required
        for a bag read from a file without run description (no ``/sub/run_info`` and no
        ``sub_autopilot_run`` record, e.g. after a conversion that dropped it): replaying
        it with guessed parameters would compare against the wrong controller.
    changes : list of (t_s, name, value), optional
        Run-time changes of the controller's parameters to apply at their times; default
        those recorded on ``/parameter_events`` in the bag (``run.meta['source']``,
        :func:`parameter_changes`); ``[]``: none.

    Returns
    -------
    ReplayResult

    Raises
    ------
    ReplayError
        No recorded commands, no measurements at all, or no run description and no
        ``parameters``.
    """
    from ..autopilot import Measurement

    meta = dict(run.meta or {})
    if parameters is not None:
        meta["parameters"] = parameters
    elif meta.get("source") and "parameters" not in meta:
        raise ReplayError(
            f"{meta['source']} has no run description (no /sub/run_info message and no "
            "'sub_autopilot_run' record, e.g. dropped by a conversion): the controller's "
            "parameters are unknown, so a replay could not tell a regression from other "
            "settings. Give them: sub-analyze replay BAG --params FILE (YAML {node: {name: "
            "value}}, e.g. config/params/controller.yaml)"
        )

    warnings = []
    tc = np.asarray(run.commands_t, float)
    rec = np.asarray(run.commands, float).reshape(-1, 3)
    if tc.size == 0 or rec.shape[0] != tc.size:
        raise ReplayError("the run has no recorded commands (/sub/surfaces/command) to compare with")
    ok = np.all(np.isfinite(rec), axis=1)
    if not ok.all():
        warnings.append(
            f"{int((~ok).sum())} recorded commands are not finite (dead controller or "
            "injected fault); they are not compared"
        )
    tm = np.asarray(run.measurements_t, float)
    ym = np.asarray(run.measurements, float).reshape(-1, 3)
    if tm.size == 0:
        if np.size(run.t) == 0:
            raise ReplayError("the run has no measurements and no truth to replay")
        warnings.append(
            "no recorded measurements (/sub/measurement): the truth is used, exact only without sensor noise"
        )
        tm = np.asarray(run.t, float)
        ym = np.column_stack(
            [np.asarray(run.heading, float), np.asarray(run.depth, float), np.asarray(run.speed, float)]
        )
    ta = np.asarray(run.surfaces_actual_t, float)
    ya = np.asarray(run.surfaces_actual, float).reshape(-1, 3)
    if ta.size == 0:
        ta = np.asarray(run.t, float)
        ya = np.asarray(run.surfaces, float).reshape(-1, 3)
    faults = [f for f in (run.meta or {}).get("faults", []) or []]
    if any("restart" in str(f).lower() for f in faults) or "kill" in str((run.meta or {}).get("scenario", "")):
        warnings.append("the run had a controller restart; the replay does not reproduce it")

    ap, used = autopilot_from_parameters(meta, schedule, overrides)
    if changes is None:
        source = (run.meta or {}).get("source")  # a bag's path (a batch run names its module)
        is_bag = isinstance(source, (str, os.PathLike)) and os.path.exists(source)
        changes = parameter_changes(source, t_origin_s=(run.meta or {}).get("t_origin_s", 0.0)) if is_bag else []
    changes = [c for c in changes if not (overrides and c[1] in overrides)]
    for t_c, name, value in changes:
        if name not in REPLAYED_CHANGES:
            warnings.append(
                f"controller parameter {name} was set to {value!r} at {t_c:.2f} s during the run; "
                "the replay does not reproduce that change"
            )
    changes = [c for c in changes if c[1] in REPLAYED_CHANGES]
    if changes:
        used["changes"] = [{"t_s": t_c, "name": n, "value": v} for t_c, n, v in changes]
    ci = 0
    orders = _orders_for_replay(run)
    ps = used["period_s"]
    injector = _recorded_faults(meta, ps)
    if injector:
        used["faults"] = f"{len(injector.topic)} injected topic fault(s) applied as in the run"
    out = np.full_like(rec, np.nan)
    modes = {}
    oi = 0
    t_last = None
    for k, t in enumerate(tc):
        # Orders due by t_k reach the controller before its step at t_k; the node submits
        # them with the time of its last step (controller_node._submit).
        while oi < len(orders) and orders[oi].t <= t + _EPS_S:
            o = orders[oi]
            ap.submit(dataclasses.replace(o, t=_core_time(o.t, ps)), t_last)
            oi += 1
        j = int(np.searchsorted(tm, t + _EPS_S, side="right")) - 1
        m = None
        if j >= 0:
            m = Measurement(
                t=_core_time(float(tm[j]), ps),
                heading_rad=float(ym[j, 0]),
                depth_ft=float(m_to_ft(ym[j, 1])),
                speed_kt=float(mps_to_kt(ym[j, 2])),
            )
        i = int(np.searchsorted(ta, t + _EPS_S, side="right")) - 1
        d = ya[i] if i >= 0 else None
        tk = _core_time(float(t), ps)
        # Changes made before this step (the node applies them between steps).
        while ci < len(changes) and changes[ci][0] < float(t) - _EPS_S:
            REPLAYED_CHANGES[changes[ci][1]](ap, changes[ci][2])
            ci += 1
        if injector and d is not None:
            # The controller node saw its inputs through the run's injected faults (sil.faults).
            m, d = injector.controller_view(tk, m, np.asarray(d, dtype=float))
        u, st = ap.step(tk, m, d)
        if injector:
            u = injector.command_view(tk, u)
        t_last = tk
        out[k] = u
        modes[st.mode] = modes.get(st.mode, 0) + 1
    diff = np.abs(np.degrees(out - rec))
    diff[~ok] = 0.0
    by = {s: float(np.max(diff[:, i])) for i, s in enumerate(SURFACES)}
    kmax = int(np.unravel_index(np.argmax(diff), diff.shape)[0])
    return ReplayResult(
        t=tc,
        recorded=rec,
        replayed=out,
        max_diff_deg=float(diff.max()),
        max_diff_by_surface_deg=by,
        t_max_diff_s=float(tc[kmax]),
        parameters=used,
        warnings=warnings,
        modes={k: v * used["period_s"] for k, v in modes.items()},
    )
