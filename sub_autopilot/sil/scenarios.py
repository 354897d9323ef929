"""Scenario files: what a SIL run does (orders, speed, environment, injected faults).

A scenario is YAML in ``config/scenarios/NAME.yaml``.  Units at this edge are
the ones a user thinks in -- degrees, feet, knots, seconds -- and every key
names its unit; :func:`load_scenario` converts to the cores' units (rad, ft,
kt, s) and checks every key, raising :class:`ScenarioError` with the file and
the key path (``step.yaml: orders[1].rate_deg_s: must be > 0, got -0.3``).

Format::

    name: step                       # defaults to the file name
    description: free text
    duration_s: 300                  # > 0
    speed_kt: 20                     # default speed (5..30); `--speed-kt` overrides it
    initial: {heading_deg: 0, depth_ft: 100}
    orders:                          # valid orders, in time order
      - {t_s: 0, heading_deg: 10}                      # step
      - {t_s: 0, depth_ft: 130}
      - {t_s: 0, heading_deg: 30, rate_deg_s: 0.3}     # ramp at a rate, or
      - {t_s: 0, depth_ft: 150, over_s: 100}           # ramp over a time (rate from the change)
    speed_profile:                   # optional: shaft-speed command, piecewise linear, kt
      - {t_s: 0, speed_kt: 5}
      - {t_s: 500, speed_kt: 30}
    environment:                     # optional, all default 0
      {current_north_kt: 0, current_east_kt: 0, noise_heading_deg: 0, noise_depth_ft: 0, seed: 0}
    envelope: {min_depth_ft: 0, max_depth_ft: 1000}    # optional, the order envelope
    faults:                          # optional, see FAULT_KINDS
      - {t_s: 100, kind: nan, topic: measurement, field: depth, duration_s: 5}
      - {t_s: 100, kind: jam, surface: sternplane, angle_deg: 10}
      - {t_s: 100, kind: kill, node: controller, restart_after_s: 5}
      - {t_s: 100, kind: order, order: {heading_deg: .nan}}     # bad input on an order topic

Fault kinds (``duration_s`` omitted = one control period; ``jam`` lasts to the end unless given):

``drop``   topic ``measurement`` | ``surfaces/actual`` | ``surfaces/command``: no message
           reaches the subscriber (it keeps the last one it had).
``freeze`` topic ``measurement`` | ``surfaces/actual``: the last message before ``t_s`` is
           delivered again, stamp included (a hung driver republishing).
``stuck``  topic ``measurement``: values frozen at ``t_s`` but freshly stamped (a stuck sensor).
``nan``    topic ``measurement`` (``field`` heading | depth | speed | all) or ``surfaces/command``
           / ``surfaces/actual`` (``field`` sternplane | fairwater | rudder | all).
``bias``   topic ``measurement``, ``field`` heading (``value`` deg) or depth (``value`` ft).
``drift``  topic ``measurement``, ``field`` heading (``value`` deg/s) or depth (``value`` ft/s):
           an error growing at that rate from ``t_s`` (a drifting sensor).
``scale``  topic ``measurement``, ``field`` heading | depth | speed: the value multiplied by
           ``value`` (``-1`` on speed: the boat at 20 kt read as -20 kt).
``stamp``  topic ``measurement``: ``value`` s added to the sample's stamp (negative: stamps
           that go backwards).
``jam``    ``surface`` sternplane | fairwater | rudder at ``angle_deg`` (within its travel).
``kill``   ``node`` controller | actuator | plant | recorder; ``restart_after_s`` optional.
``order``  an order sent raw at ``t_s`` (``heading_deg``/``depth_ft`` with optional
           ``rate_deg_s``/``rate_ft_s``, ``frame_id``); it may be invalid on purpose.

:data:`BATCH_FAULTS` lists what the in-process batch runner can inject; the ROS runner does
the rest (killing the plant or the recorder).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import yaml

from sub_sim.units import wrap_angle

from ..errors import ScenarioError
from ..orders import DepthOrder, HeadingOrder

__all__ = [
    "ScenarioError",
    "Scenario",
    "Fault",
    "FAULT_KINDS",
    "BATCH_FAULTS",
    "load_scenario",
    "scenario_from_dict",
    "scenario_dir",
    "list_scenarios",
    "SPEED_RANGE_KT",
]

#: Speeds a scenario may ask for, kt (the vehicle's modelled range).
SPEED_RANGE_KT = (5.0, 30.0)
#: Fault kinds and the topics / targets each accepts.
FAULT_KINDS = {
    "drop": ("measurement", "surfaces/actual", "surfaces/command"),
    "freeze": ("measurement", "surfaces/actual"),
    "stuck": ("measurement",),
    "nan": ("measurement", "surfaces/command", "surfaces/actual"),
    "bias": ("measurement",),
    "drift": ("measurement",),
    "scale": ("measurement",),
    "stamp": ("measurement",),
    "jam": (),
    "kill": (),
    "order": (),
}
NODES = ("controller", "actuator", "plant", "recorder")
#: (kind, topic or node) pairs the batch runner supports; "*" for any topic of the kind.
BATCH_FAULTS = {
    ("drop", "*"),
    ("freeze", "*"),
    ("stuck", "*"),
    ("nan", "*"),
    ("bias", "*"),
    ("drift", "*"),
    ("scale", "*"),
    ("stamp", "*"),
    ("jam", "*"),
    ("order", "*"),
    ("kill", "controller"),
    ("kill", "actuator"),
}
MEAS_FIELDS = ("heading", "depth", "speed", "all")
SURF_FIELDS = ("sternplane", "fairwater", "rudder", "all")
TRAVEL_DEG = {"sternplane": 40.0, "fairwater": 20.0, "rudder": 40.0}


@dataclass(frozen=True)
class Fault:
    """One injected fault, in core units (rad, ft, s).

    Attributes
    ----------
    t : float
        Start, s.
    kind : str
        See :data:`FAULT_KINDS`.
    topic : str
        Topic for topic faults (``""`` otherwise).
    field : str
        Field for ``nan``/``bias`` (``"all"`` by default for ``nan``).
    duration_s : float or None
        Length, s; None = one control period (``jam``: to the end).
    value : float
        ``bias``: heading rad or depth ft; ``jam``: angle rad.
    surface : str
        ``jam``: the surface.
    node : str
        ``kill``: the node.
    restart_after_s : float or None
        ``kill``: restart delay, s (None: stays dead).
    order : HeadingOrder or DepthOrder or None
        ``order``: the raw order (not validated).
    """

    t: float
    kind: str
    topic: str = ""
    field: str = ""
    duration_s: float | None = None
    value: float = 0.0
    surface: str = ""
    node: str = ""
    restart_after_s: float | None = None
    order: object = None

    def active(self, t, period_s):
        """True while the fault acts at time ``t`` (one sample when ``duration_s`` is None)."""
        eps = 1e-9 * max(1.0, abs(t))
        if t < self.t - eps:
            return False
        if self.duration_s is None:
            return self.kind == "jam" or t < self.t + period_s - eps
        return t < self.t + self.duration_s - eps

    @property
    def batch_supported(self) -> bool:
        """Can :func:`sub_autopilot.sil.batch.run` inject it in-process?"""
        target = self.node if self.kind == "kill" else "*"
        return (self.kind, target) in BATCH_FAULTS


@dataclass(frozen=True)
class Scenario:
    """A validated scenario in core units (rad, ft, kt, s); see the module docstring."""

    name: str
    duration_s: float
    speed_kt: float
    initial_heading_rad: float = 0.0
    initial_depth_ft: float = 100.0
    orders: tuple = ()
    speed_profile: tuple = ()  # ((t_s, speed_kt), ...)
    current_north_kt: float = 0.0
    current_east_kt: float = 0.0
    noise_heading_rad: float = 0.0
    noise_depth_ft: float = 0.0
    seed: int = 0
    min_depth_ft: float = 0.0
    max_depth_ft: float = 1000.0
    faults: tuple = ()
    description: str = ""
    source: str = ""

    def speed_command_kt(self, t, default_kt=None):
        """Shaft-speed command at ``t`` s from the profile, kt (``default_kt`` or ``speed_kt`` without one)."""
        base = self.speed_kt if default_kt is None else default_kt
        prof = self.speed_profile
        if not prof:
            return base
        if t <= prof[0][0]:
            return prof[0][1]
        for (t0, s0), (t1, s1) in zip(prof[:-1], prof[1:]):
            if t <= t1:
                return s0 + (s1 - s0) * (t - t0) / (t1 - t0)
        return prof[-1][1]


# ---------------------------------------------------------------------------- parsing helpers
class _Ctx:
    def __init__(self, origin):
        self.origin = origin

    def fail(self, key, msg):
        raise ScenarioError(f"{self.origin}: {key}: {msg}")

    def mapping(self, key, value, allowed):
        if not isinstance(value, dict):
            self.fail(key, f"must be a mapping, got {type(value).__name__} {value!r}")
        unknown = sorted(set(value) - set(allowed))
        if unknown:
            self.fail(key, f"unknown key(s) {unknown}; allowed {sorted(allowed)}")
        return value

    def number(self, key, value, lo=-math.inf, hi=math.inf, lo_open=False, allow_nonfinite=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {value!r}")
        v = float(value)
        if allow_nonfinite and not math.isfinite(v):
            return v
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v!r}")
        if v < lo or v > hi or (lo_open and v == lo):
            self.fail(key, f"must be in {'(' if lo_open else '['}{lo}, {hi}], got {v!r}")
        return v

    def choice(self, key, value, choices):
        if value not in choices:
            self.fail(key, f"must be one of {list(choices)}, got {value!r}")
        return value


def _order(ctx, key, o, prev, duration, raw=False):
    """Parse one order mapping; ``prev`` holds the previous ordered heading (rad) and depth (ft)."""
    o = ctx.mapping(key, o, {"t_s", "heading_deg", "depth_ft", "rate_deg_s", "rate_ft_s", "over_s", "frame_id"})
    has_h, has_d = "heading_deg" in o, "depth_ft" in o
    if has_h == has_d:
        ctx.fail(key, "an order needs exactly one of heading_deg or depth_ft")
    t = (
        ctx.number(f"{key}.t_s", o.get("t_s", 0.0), 0.0, duration)
        if not raw
        else ctx.number(f"{key}.t_s", o.get("t_s", 0.0), 0.0, math.inf)
    )
    frame = o.get("frame_id", "map_ned")
    if not isinstance(frame, str):
        ctx.fail(f"{key}.frame_id", f"must be a string, got {frame!r}")
    wrong = "rate_ft_s" if has_h else "rate_deg_s"
    if wrong in o:
        ctx.fail(f"{key}.{wrong}", f"does not apply to a {'heading' if has_h else 'depth'} order")
    if "over_s" in o and ("rate_deg_s" in o or "rate_ft_s" in o):
        ctx.fail(f"{key}.over_s", "give either a rate or over_s, not both")
    nf = raw
    if has_h:
        value = math.radians(ctx.number(f"{key}.heading_deg", o["heading_deg"], allow_nonfinite=nf))
        rate = None
        if "rate_deg_s" in o:
            r = ctx.number(
                f"{key}.rate_deg_s",
                o["rate_deg_s"],
                allow_nonfinite=nf,
                **({} if raw else {"lo": 0.0, "lo_open": True}),
            )
            rate = math.radians(r)
        elif "over_s" in o:
            over = ctx.number(f"{key}.over_s", o["over_s"], 0.0, math.inf, lo_open=True)
            change = abs(wrap_angle(value - prev["heading"])) if math.isfinite(value) else math.nan
            if not change > 0.0:
                ctx.fail(f"{key}.over_s", "the order does not change the heading; over_s needs a change")
            rate = change / over
        if math.isfinite(value):
            prev["heading"] = value
        return HeadingOrder(
            value, ramp=rate is not None, rate_rad_s=rate if rate is not None else 0.0, t=t, frame_id=frame
        )
    value = ctx.number(f"{key}.depth_ft", o["depth_ft"], allow_nonfinite=nf)
    rate = None
    if "rate_ft_s" in o:
        rate = ctx.number(
            f"{key}.rate_ft_s", o["rate_ft_s"], allow_nonfinite=nf, **({} if raw else {"lo": 0.0, "lo_open": True})
        )
    elif "over_s" in o:
        over = ctx.number(f"{key}.over_s", o["over_s"], 0.0, math.inf, lo_open=True)
        change = abs(value - prev["depth"])
        if not change > 0.0:
            ctx.fail(f"{key}.over_s", "the order does not change the depth; over_s needs a change")
        rate = change / over
    if math.isfinite(value):
        prev["depth"] = value
    return DepthOrder(value, ramp=rate is not None, rate_ft_s=rate if rate is not None else 0.0, t=t, frame_id=frame)


def _fault(ctx, key, f, duration, prev):
    f = ctx.mapping(
        key,
        f,
        {
            "t_s",
            "kind",
            "topic",
            "field",
            "duration_s",
            "value",
            "surface",
            "angle_deg",
            "node",
            "restart_after_s",
            "order",
        },
    )
    kind = ctx.choice(f"{key}.kind", f.get("kind"), tuple(FAULT_KINDS))
    t = ctx.number(f"{key}.t_s", f.get("t_s"), 0.0, duration) if "t_s" in f else ctx.fail(f"{key}.t_s", "missing")
    dur = None
    if "duration_s" in f:
        dur = ctx.number(f"{key}.duration_s", f["duration_s"], 0.0, math.inf, lo_open=True)
    needs = {
        "drop": {"topic"},
        "freeze": {"topic"},
        "stuck": {"topic"},
        "nan": {"topic"},
        "bias": {"topic", "field", "value"},
        "drift": {"topic", "field", "value"},
        "scale": {"topic", "field", "value"},
        "stamp": {"topic", "value"},
        "jam": {"surface", "angle_deg"},
        "kill": {"node"},
        "order": {"order"},
    }[kind]
    allowed = needs | {"t_s", "kind", "duration_s"} | {"nan": {"field"}, "kill": {"restart_after_s"}}.get(kind, set())
    for k in needs:
        if k not in f:
            ctx.fail(f"{key}.{k}", f"missing (a {kind} fault needs {sorted(needs)})")
    extra = sorted(set(f) - allowed)
    if extra:
        ctx.fail(f"{key}", f"key(s) {extra} do not apply to a {kind} fault; allowed {sorted(allowed)}")
    kw = {}
    if "topic" in needs:
        topic = ctx.choice(f"{key}.topic", f["topic"], FAULT_KINDS[kind])
        kw["topic"] = topic
        if kind in ("nan", "bias", "drift", "scale"):
            fields = MEAS_FIELDS if topic == "measurement" else SURF_FIELDS
            if kind in ("bias", "drift"):
                fields = ("heading", "depth")
            elif kind == "scale":
                fields = ("heading", "depth", "speed")
            fld = ctx.choice(f"{key}.field", f.get("field", "all"), fields)
            kw["field"] = fld
            if kind in ("bias", "drift"):
                v = ctx.number(f"{key}.value", f["value"])
                kw["value"] = math.radians(v) if fld == "heading" else v
            elif kind == "scale":
                kw["value"] = ctx.number(f"{key}.value", f["value"])
        if kind == "stamp":
            kw["value"] = ctx.number(f"{key}.value", f["value"], -1e6, 1e6)
    if kind == "jam":
        surf = ctx.choice(f"{key}.surface", f["surface"], tuple(TRAVEL_DEG))
        a = ctx.number(f"{key}.angle_deg", f["angle_deg"], -TRAVEL_DEG[surf], TRAVEL_DEG[surf])
        kw.update(surface=surf, value=math.radians(a))
    if kind == "kill":
        kw["node"] = ctx.choice(f"{key}.node", f["node"], NODES)
        if "restart_after_s" in f:
            kw["restart_after_s"] = ctx.number(f"{key}.restart_after_s", f["restart_after_s"], 0.0, math.inf)
    if kind == "order":
        o = dict(f["order"]) if isinstance(f["order"], dict) else f["order"]
        if isinstance(o, dict):
            o.setdefault("t_s", t)
        kw["order"] = _order(ctx, f"{key}.order", o, dict(prev), duration, raw=True)
    return Fault(t=t, kind=kind, duration_s=dur, **kw)


def scenario_from_dict(data, origin="<dict>", name=None) -> Scenario:
    """Validate a scenario mapping (YAML units) and return it in core units."""
    ctx = _Ctx(origin)
    data = ctx.mapping(
        "scenario",
        data,
        {
            "name",
            "description",
            "duration_s",
            "speed_kt",
            "initial",
            "orders",
            "speed_profile",
            "environment",
            "envelope",
            "faults",
        },
    )
    nm = data.get("name", name)
    if not isinstance(nm, str) or not nm:
        ctx.fail("name", f"must be a non-empty string, got {nm!r}")
    for k in ("duration_s", "speed_kt"):
        if k not in data:
            ctx.fail(k, "missing")
    duration = ctx.number("duration_s", data["duration_s"], 0.0, 1e6, lo_open=True)
    speed = ctx.number("speed_kt", data["speed_kt"], *SPEED_RANGE_KT)
    init = ctx.mapping("initial", data.get("initial", {}), {"heading_deg", "depth_ft"})
    h0 = math.radians(ctx.number("initial.heading_deg", init.get("heading_deg", 0.0)))
    env_in = ctx.mapping("envelope", data.get("envelope", {}), {"min_depth_ft", "max_depth_ft"})
    zmin = ctx.number("envelope.min_depth_ft", env_in.get("min_depth_ft", 0.0))
    zmax = ctx.number("envelope.max_depth_ft", env_in.get("max_depth_ft", 1000.0))
    if not zmin < zmax:
        ctx.fail("envelope", f"min_depth_ft {zmin} must be < max_depth_ft {zmax}")
    z0 = ctx.number("initial.depth_ft", init.get("depth_ft", 100.0), zmin, zmax)
    prev = {"heading": h0, "depth": z0}
    orders = []
    raw_orders = data.get("orders", []) or []
    if not isinstance(raw_orders, list):
        ctx.fail("orders", f"must be a list, got {raw_orders!r}")
    for i, o in enumerate(raw_orders):
        od = _order(ctx, f"orders[{i}]", o, prev, duration)
        if isinstance(od, DepthOrder) and not (zmin <= od.depth_ft <= zmax):
            ctx.fail(f"orders[{i}].depth_ft", f"{od.depth_ft} ft is outside the envelope [{zmin}, {zmax}] ft")
        if orders and od.t < orders[-1].t:
            ctx.fail(f"orders[{i}].t_s", f"orders must be in time order ({od.t} s after {orders[-1].t} s)")
        orders.append(od)
    prof = []
    raw_prof = data.get("speed_profile", []) or []
    if not isinstance(raw_prof, list):
        ctx.fail("speed_profile", f"must be a list, got {raw_prof!r}")
    for i, p in enumerate(raw_prof):
        p = ctx.mapping(f"speed_profile[{i}]", p, {"t_s", "speed_kt"})
        for k in ("t_s", "speed_kt"):
            if k not in p:
                ctx.fail(f"speed_profile[{i}].{k}", "missing")
        tp = ctx.number(f"speed_profile[{i}].t_s", p["t_s"], 0.0, duration)
        sp = ctx.number(f"speed_profile[{i}].speed_kt", p["speed_kt"], *SPEED_RANGE_KT)
        if prof and tp <= prof[-1][0]:
            ctx.fail(f"speed_profile[{i}].t_s", f"times must increase ({tp} s after {prof[-1][0]} s)")
        prof.append((tp, sp))
    env = ctx.mapping(
        "environment",
        data.get("environment", {}) or {},
        {"current_north_kt", "current_east_kt", "noise_heading_deg", "noise_depth_ft", "seed"},
    )
    seed = env.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        ctx.fail("environment.seed", f"must be a non-negative integer, got {seed!r}")
    faults = []
    raw_faults = data.get("faults", []) or []
    if not isinstance(raw_faults, list):
        ctx.fail("faults", f"must be a list, got {raw_faults!r}")
    for i, f in enumerate(raw_faults):
        faults.append(_fault(ctx, f"faults[{i}]", f, duration, prev))
    desc = data.get("description", "")
    if not isinstance(desc, str):
        ctx.fail("description", f"must be a string, got {desc!r}")
    return Scenario(
        name=nm,
        duration_s=duration,
        speed_kt=speed,
        initial_heading_rad=h0,
        initial_depth_ft=z0,
        orders=tuple(orders),
        speed_profile=tuple(prof),
        current_north_kt=ctx.number("environment.current_north_kt", env.get("current_north_kt", 0.0), -10, 10),
        current_east_kt=ctx.number("environment.current_east_kt", env.get("current_east_kt", 0.0), -10, 10),
        noise_heading_rad=math.radians(
            ctx.number("environment.noise_heading_deg", env.get("noise_heading_deg", 0.0), 0.0, 10.0)
        ),
        noise_depth_ft=ctx.number("environment.noise_depth_ft", env.get("noise_depth_ft", 0.0), 0.0, 50.0),
        seed=seed,
        min_depth_ft=zmin,
        max_depth_ft=zmax,
        faults=tuple(faults),
        description=desc,
        source=origin,
    )


def scenario_dir() -> str:
    """``$SUB_SCENARIOS_DIR`` if set, else ``config/scenarios`` as the project's one data
    lookup finds it (:func:`sub_sim.config_data.config_dir`: source tree, installed share/,
    ament prefixes)."""
    env = os.environ.get("SUB_SCENARIOS_DIR")
    if env:
        return env
    from sub_sim.config_data import ConfigNotFound, config_candidates, config_dir  # noqa: PLC0415

    try:
        return str(config_dir("scenarios"))
    except ConfigNotFound:
        return str(config_candidates()[0] / "scenarios")


def list_scenarios() -> list:
    """Names of the shipped scenarios."""
    d = scenario_dir()
    if not os.path.isdir(d):
        return []
    return sorted(f[:-5] for f in os.listdir(d) if f.endswith(".yaml"))


def load_scenario(name_or_path) -> Scenario:
    """Load a scenario by name (``config/scenarios/NAME.yaml``) or path; ``ScenarioError`` if malformed."""
    p = os.fspath(name_or_path)
    if not (p.endswith((".yaml", ".yml")) or os.sep in p):
        p = os.path.join(scenario_dir(), p + ".yaml")
    if not os.path.isfile(p):
        raise ScenarioError(f"{p}: no such scenario file (shipped: {', '.join(list_scenarios())})")
    base = os.path.basename(p)
    try:
        with open(p, "r", encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{base}: not valid YAML: {exc}") from None
    stem = os.path.splitext(base)[0]
    return scenario_from_dict(data, origin=base, name=stem)
