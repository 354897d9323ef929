"""Topic faults and surface jams: the plain-Python core shared by the batch runner and the nodes.

The batch runner (:mod:`sub_autopilot.sil.batch`) and the lockstep node graph apply a
scenario's topic faults with the same object, so that a graph run and a batch run of the
same fault scenario agree sample for sample:

* :meth:`FaultInjector.controller_view` -- what the controller receives at ``t_k``: the
  measurement (``drop``/``freeze``/``stuck``/``nan``/``bias``/``drift``/``scale``/``stamp`` on
  ``measurement``) and the
  actual-deflection feedback (``drop``/``freeze``/``nan`` on ``surfaces/actual``).  The
  plant always moves with the physical deflection, and the recorded ``/sub/measurement`` and
  ``/sub/surfaces/actual`` topics stay the truth; the controller node calls this on the pair
  it steps with.
* :meth:`FaultInjector.command_view` -- what the actuator receives (``drop``/``nan`` on
  ``surfaces/command``); the controller node publishes it on ``/sub/surfaces/command``, so
  the bag records the faulty command, as the batch runner's ``Run.commands`` does.
* :meth:`FaultInjector.apply_jams` -- ``jam`` faults on an
  :class:`~sub_autopilot.actuator.ActuatorModel` (jammed at ``t_s``, released after
  ``duration_s`` if given); the actuator node calls it before each period's step.

``drop`` hands on the last message delivered before (a subscriber keeps what it had; in the
lockstep graph the chain still runs, the stale copy carries its old stamp); ``freeze`` the
last one before the fault began; ``stuck`` its values with a fresh stamp.

Faults cross the process boundary as YAML (:func:`faults_to_yaml`, :func:`faults_from_yaml`;
core units: rad, ft, s), passed by the graph runner as the nodes' ``faults`` parameter.
No ROS import here.
"""

from __future__ import annotations

import math

import numpy as np
import yaml

from ..autopilot import Measurement
from .scenarios import Fault

__all__ = ["FaultInjector", "TOPIC_KINDS", "faults_to_yaml", "faults_from_yaml", "topic_faults", "jam_faults"]

#: Fault kinds this module applies (the rest -- kill, order -- are the runners' business).
TOPIC_KINDS = ("drop", "freeze", "stuck", "nan", "bias", "drift", "scale", "stamp")
SURFACES = ("sternplane", "fairwater", "rudder")
_FIELDS = ("t", "kind", "topic", "field", "duration_s", "value", "surface")
EPS = 1e-9


def topic_faults(faults):
    """The topic faults of ``faults`` (:data:`TOPIC_KINDS`), in their order."""
    return [f for f in faults if f.kind in TOPIC_KINDS]


def jam_faults(faults):
    """The ``jam`` faults of ``faults``."""
    return [f for f in faults if f.kind == "jam"]


def faults_to_yaml(faults) -> str:
    """The topic and jam faults of ``faults`` as a YAML list (core units); other kinds are left out."""
    out = []
    for f in faults:
        if f.kind in TOPIC_KINDS or f.kind == "jam":
            out.append({k: getattr(f, k) for k in _FIELDS})
    return yaml.safe_dump(out, sort_keys=True)


def faults_from_yaml(text) -> list:
    """Inverse of :func:`faults_to_yaml` (``""`` -> no faults); ``ValueError`` on a malformed list."""
    if not text or not str(text).strip():
        return []
    data = yaml.safe_load(text)
    if data is None:
        return []
    if not isinstance(data, list):
        raise ValueError(f"faults: expected a YAML list of faults, got {type(data).__name__}")
    out = []
    for i, d in enumerate(data):
        if not isinstance(d, dict) or "t" not in d or "kind" not in d:
            raise ValueError(f"faults[{i}]: expected a mapping with t and kind, got {d!r}")
        unknown = set(d) - set(_FIELDS)
        if unknown:
            raise ValueError(f"faults[{i}]: unknown key(s) {sorted(unknown)}; allowed {list(_FIELDS)}")
        if d["kind"] not in TOPIC_KINDS + ("jam",):
            raise ValueError(f"faults[{i}].kind: must be one of {TOPIC_KINDS + ('jam',)}, got {d['kind']!r}")
        kw = {k: d[k] for k in _FIELDS if k in d}
        kw["t"] = float(kw["t"])
        if kw.get("duration_s") is not None:
            kw["duration_s"] = float(kw["duration_s"])
        if "value" in kw:
            kw["value"] = float(kw["value"])
        out.append(Fault(**kw))
    return out


def _nan_fields(values, field):
    v = np.array(values, dtype=float)
    idx = range(3) if field == "all" else [SURFACES.index(field)]
    for i in idx:
        v[i] = math.nan
    return v


class FaultInjector:
    """Applies topic faults and jams at sample times ``t_k`` (see the module docstring).

    Parameters
    ----------
    faults : iterable of Fault
        A scenario's faults; kinds other than topic faults and ``jam`` are ignored.
    period_s : float
        Controller period Ts, s (a fault without ``duration_s`` lasts one period).
    initial_actual, initial_command : (3,) arrays or None
        The deflection / command a subscriber holds before the first message (the trim
        deflection at the start); None: the first one passed in.
    """

    def __init__(self, faults, period_s, initial_actual=None, initial_command=None):
        faults = list(faults)
        self.topic = topic_faults(faults)
        self.jams = jam_faults(faults)
        self.period_s = float(period_s)
        self.y_delivered = None
        self.d_delivered = None if initial_actual is None else np.array(initial_actual, dtype=float)
        self.u_delivered = None if initial_command is None else np.array(initial_command, dtype=float)
        self._freeze = {}
        self._jam_state = {}  # index of the jam fault -> "jammed" | "released"

    def __bool__(self):
        return bool(self.topic or self.jams)

    def active(self, t):
        """The topic faults acting at ``t`` (for reports)."""
        return [f for f in self.topic if f.active(t, self.period_s)]

    # ------------------------------------------------------------------ controller inputs
    def controller_view(self, t, y, d, actual_missing=False):
        """The measurement and actual deflections the controller receives at ``t``.

        ``y`` is the plant's measurement (:class:`~sub_autopilot.autopilot.Measurement`) and
        ``d`` the actual deflections (3,) at ``t``; ``actual_missing``: no actual message
        arrives at all (a dead actuator; the controller keeps the last one it had).
        """
        if self.d_delivered is None:
            self.d_delivered = np.array(d, dtype=float)
        y_seen, d_seen = y, d
        for f in self.topic:
            if not f.active(t, self.period_s):
                if f.kind in ("freeze", "stuck"):
                    self._freeze.pop(id(f), None)
                continue
            if f.topic == "measurement":
                if f.kind == "drop":
                    y_seen = self.y_delivered
                elif f.kind == "freeze":
                    y_seen = self._freeze.setdefault(id(f), self.y_delivered)
                elif f.kind == "stuck":
                    s = self._freeze.setdefault(id(f), y_seen)
                    y_seen = Measurement(t=t, heading_rad=s.heading_rad, depth_ft=s.depth_ft, speed_kt=s.speed_kt)
                elif f.kind == "nan" and y_seen is not None:
                    nan = math.nan
                    y_seen = Measurement(
                        t=y_seen.t,
                        heading_rad=nan if f.field in ("heading", "all") else y_seen.heading_rad,
                        depth_ft=nan if f.field in ("depth", "all") else y_seen.depth_ft,
                        speed_kt=nan if f.field in ("speed", "all") else y_seen.speed_kt,
                    )
                elif f.kind == "bias" and y_seen is not None:
                    y_seen = Measurement(
                        t=y_seen.t,
                        speed_kt=y_seen.speed_kt,
                        heading_rad=y_seen.heading_rad + (f.value if f.field == "heading" else 0.0),
                        depth_ft=y_seen.depth_ft + (f.value if f.field == "depth" else 0.0),
                    )
                elif f.kind == "drift" and y_seen is not None:
                    off = f.value * (t - f.t)  # grows from 0 at the fault's start
                    y_seen = Measurement(
                        t=y_seen.t,
                        speed_kt=y_seen.speed_kt,
                        heading_rad=y_seen.heading_rad + (off if f.field == "heading" else 0.0),
                        depth_ft=y_seen.depth_ft + (off if f.field == "depth" else 0.0),
                    )
                elif f.kind == "scale" and y_seen is not None:
                    y_seen = Measurement(
                        t=y_seen.t,
                        speed_kt=y_seen.speed_kt * (f.value if f.field == "speed" else 1.0),
                        heading_rad=y_seen.heading_rad * (f.value if f.field == "heading" else 1.0),
                        depth_ft=y_seen.depth_ft * (f.value if f.field == "depth" else 1.0),
                    )
                elif f.kind == "stamp" and y_seen is not None:
                    y_seen = Measurement(
                        t=y_seen.t + f.value,
                        speed_kt=y_seen.speed_kt,
                        heading_rad=y_seen.heading_rad,
                        depth_ft=y_seen.depth_ft,
                    )
            elif f.topic == "surfaces/actual":
                if f.kind in ("drop", "freeze"):
                    d_seen = self.d_delivered
                elif f.kind == "nan":
                    d_seen = _nan_fields(d_seen, f.field)
        if actual_missing:
            d_seen = self.d_delivered
        self.y_delivered, self.d_delivered = y_seen, d_seen
        return y_seen, d_seen

    # ------------------------------------------------------------------ actuator input
    def command_view(self, t, u):
        """The command the actuator receives at ``t`` for the controller's ``u`` (3,)."""
        if self.u_delivered is None:
            self.u_delivered = np.array(u, dtype=float)
        u_seen = u
        fault = None
        for f in self.topic:
            if f.topic == "surfaces/command" and f.active(t, self.period_s):
                fault = f  # the last active one acts (as the batch runner did)
        if fault is not None:
            if fault.kind == "drop":
                u_seen = self.u_delivered
            elif fault.kind == "nan":
                u_seen = _nan_fields(u, fault.field)
        self.u_delivered = u_seen
        return u_seen

    # ------------------------------------------------------------------ jams
    def apply_jams(self, t, actuator):
        """Jam / release ``actuator``'s surfaces for the jam faults due at ``t``; returns the events.

        Idempotent per fault and state-based: an actuator built anew (a restart) while a jam is
        active gets it again at its first period.
        """
        events = []
        for i, f in enumerate(self.jams):
            state = self._jam_state.get(i)
            if t >= f.t - EPS and state is None:
                actuator.jam(f.surface, f.value)
                state = self._jam_state[i] = "jammed"
                events.append(f"jam {f.surface} at {math.degrees(f.value):.3g} deg (t = {t:g} s)")
            elif state == "jammed" and actuator.jams[SURFACES.index(f.surface)] is None:
                actuator.jam(f.surface, f.value)  # a new actuator (restart): the jam persists
                events.append(f"jam {f.surface} at {math.degrees(f.value):.3g} deg again (t = {t:g} s)")
            if state == "jammed" and f.duration_s is not None and t >= f.t + f.duration_s - EPS:
                actuator.release(f.surface)
                self._jam_state[i] = "released"
                events.append(f"release {f.surface} (t = {t:g} s)")
        return events
