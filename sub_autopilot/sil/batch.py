"""Batch runner: plant, autopilot and actuator in one process, no ROS.

:func:`run` plays a :class:`~sub_autopilot.sil.scenarios.Scenario` through
:class:`~sub_autopilot.sil.lockstep.LockstepStep` (the step semantics the node
graph reproduces; docs/sil.md), injecting the faults that can be done
in-process (:data:`~sub_autopilot.sil.scenarios.BATCH_FAULTS`), and returns a
:class:`~sub_autopilot.analysis.run.Run` (SI units, like a bag read back).

Order delivery mimics the order topics (reliable, transient-local, depth 1):
an order reaches the controller at the first sample ``t_k >= t_order``; a
restarted controller receives the last message of each order topic again
(valid or not).  Faults on ``surfaces/actual`` act on the controller's view of
the deflections (the surface-position feedback); the plant always moves with
the physical deflection.  A dead controller leaves the actuator with its last
command; a dead actuator leaves the surfaces where they are.
"""

from __future__ import annotations

import math
import time

import numpy as np

from sub_sim.environment import Environment
from sub_sim.units import FT, ft_to_m, kt_to_fps

from ..actuator import ActuatorModel
from ..analysis.run import OrderEvent, Run
from ..autopilot import Autopilot
from ..orders import DepthOrder, Envelope
from .faults import FaultInjector
from .lockstep import integrate_period, sense
from .scenarios import Scenario, ScenarioError, load_scenario

__all__ = ["run", "fly", "make_plant", "default_schedule", "PLANTS", "compensator_prototype"]

PLANTS = ("nonlinear", "linear")
_PROTOTYPES = []  # [(schedule, period_s, DiscreteMBC)], most recent last


def compensator_prototype(schedule, period_s):
    """A :class:`DiscreteMBC` for ``schedule`` at ``period_s``, built once and reused.

    Building one discretizes the schedule on its speed grid (seconds); runs and
    controller restarts get deep copies of it (identical numbers, fresh state).
    """
    from ..mbc import DiscreteMBC  # noqa: PLC0415

    for sch, ts, mbc in _PROTOTYPES:
        if sch is schedule and ts == period_s:
            return mbc
    mbc = DiscreteMBC(schedule, period_s=period_s)
    _PROTOTYPES.append((schedule, period_s, mbc))
    del _PROTOTYPES[:-4]
    return mbc


_SCHEDULES = {}  # name -> GainSchedule, loaded once per process


def default_schedule(plant):
    """The name of the schedule a batch run uses by default: ``thesis`` (the thesis's own
    5/10/20 kt designs) for ``plant="linear"`` (the thesis's models), ``plant`` (matched to
    the project's vehicle, with integral action) otherwise."""
    return "thesis" if plant == "linear" else "plant"


def _schedule(schedule):
    """A GainSchedule from a name or path (:func:`sub_autopilot.schedule.load_schedule`,
    cached per process) or a GainSchedule as it is."""
    if not isinstance(schedule, (str, bytes)) and not hasattr(schedule, "__fspath__"):
        return schedule
    from ..schedule import load_schedule  # noqa: PLC0415

    key = str(schedule)
    if key not in _SCHEDULES:
        _SCHEDULES[key] = load_schedule(key)
    return _SCHEDULES[key]


def make_plant(kind, speed_kt, environment=None):
    """The plant of a batch run: ``"nonlinear"`` (the project's vehicle) or ``"linear"``
    (the thesis's corrected model at 5, 10 or 20 kt); an object with ``derivatives`` passes through."""
    if not isinstance(kind, str):
        return kind
    if kind == "nonlinear":
        from sub_sim.plant import NonlinearPlant  # noqa: PLC0415

        return NonlinearPlant(environment=environment)
    if kind == "linear":
        from sub_sim.plant import LinearPlant  # noqa: PLC0415
        from sub_sim.thesis_models import thesis_model  # noqa: PLC0415

        return LinearPlant(thesis_model(speed_kt), environment=environment)
    raise ValueError(f"plant must be one of {PLANTS} or a plant object, got {kind!r}")


def _order_event(o):
    if isinstance(o, DepthOrder):
        return OrderEvent(t=o.t, kind="depth", value=ft_to_m(o.depth_ft), ramp=o.ramp, rate=ft_to_m(o.rate_ft_s))
    return OrderEvent(t=o.t, kind="heading", value=o.heading_rad, ramp=o.ramp, rate=o.rate_rad_s)


def checked_run(scenario, speed_kt, period_s, runner, instead):
    """(scenario, speed kt, periods) of a run in one process, checked: the speed within 5-30 kt,
    the duration a whole number of periods, every fault one this backend injects (``runner``
    names it in the error, ``instead`` says what to use)."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    spd = float(sc.speed_kt if speed_kt is None else speed_kt)
    if not (5.0 <= spd <= 30.0):
        raise ValueError(f"speed_kt must be in [5, 30] kt, got {speed_kt!r}")
    n_steps = int(round(sc.duration_s / period_s))
    if not math.isclose(n_steps * period_s, sc.duration_s, rel_tol=1e-9, abs_tol=1e-9):
        raise ValueError(f"scenario duration {sc.duration_s} s is not a whole number of periods {period_s} s")
    unsupported = [f for f in sc.faults if not f.batch_supported]
    if unsupported:
        raise ScenarioError(
            f"{sc.source or sc.name}: {runner} cannot inject {[(f.kind, f.node or f.topic) for f in unsupported]}; "
            + instead
        )
    return sc, spd, n_steps


def run(
    scenario,
    speed_kt=None,
    plant="nonlinear",
    period_s=0.1,
    substeps=1,
    schedule=None,
    estimator_input="actual",
    actuator_options=None,
    autopilot_options=None,
    record_status=True,
    order_mode="shaped",
) -> Run:
    """Run a scenario in one process.

    Parameters
    ----------
    scenario : Scenario, str or path
        A scenario or the name/path of its YAML file.
    speed_kt : float or None
        Initial speed, kt (default the scenario's); the plant starts trimmed at it.
    plant : {"nonlinear", "linear"} or plant object
        ``"linear"`` uses the thesis's corrected model at ``speed_kt`` (5, 10 or 20 kt).
    period_s : float
        Controller period Ts, s.
    substeps : int
        RK4 substeps of the plant per period (the plant step is ``period_s / substeps``).
    schedule : GainSchedule, str or None
        A schedule, or its name / path (:data:`sub_autopilot.schedule.SCHEDULES`); default
        :func:`default_schedule` (``thesis`` for the linear plant, ``plant`` for the nonlinear one).
    order_mode : {"shaped", "thesis"}
        The autopilot's order handling (:data:`sub_autopilot.autopilot.ORDER_MODES`).
    estimator_input : {"actual", "commanded"}
        See :class:`~sub_autopilot.autopilot.Autopilot` (``"commanded"`` is the naive variant).
    actuator_options, autopilot_options : dict or None
        Extra keyword arguments of :class:`ActuatorModel` and :class:`Autopilot`.
    record_status : bool
        Keep per-sample modes and the fault log in ``Run.meta``.

    Returns
    -------
    Run
        Sampled at ``t_k = k Ts``, k = 0..N (N = duration / Ts); SI units.
    """
    sc, spd, n_steps = checked_run(scenario, speed_kt, period_s, "the batch runner", "use the ROS runner (sub-sil run)")
    env = Environment(
        current_north_fps=kt_to_fps(sc.current_north_kt),
        current_east_fps=kt_to_fps(sc.current_east_kt),
        noise_psi_rad=sc.noise_heading_rad,
        noise_z_ft=sc.noise_depth_ft,
        seed=sc.seed,
    )
    p = make_plant(plant, spd, env)
    if sc.speed_profile and not hasattr(p, "set_speed_command"):
        raise ScenarioError(f"{sc.source or sc.name}: speed_profile needs the nonlinear plant (plant={plant!r})")
    schedule_name = schedule if isinstance(schedule, str) else None
    if schedule is None:
        schedule_name = default_schedule(plant if isinstance(plant, str) else "nonlinear")
        schedule = schedule_name
    schedule = _schedule(schedule)
    tr = p.trim(spd)
    x0 = np.array(tr.x, dtype=float)
    x0[8] = sc.initial_heading_rad
    x0[9] = sc.initial_depth_ft
    act_opts = dict(actuator_options or {})
    ap_opts = dict(autopilot_options or {})
    mode = ap_opts.pop("order_mode", order_mode)
    envelope = Envelope(min_depth_ft=sc.min_depth_ft, max_depth_ft=sc.max_depth_ft)

    proto = compensator_prototype(schedule, period_s)

    def new_autopilot():
        return Autopilot(
            schedule,
            period_s=period_s,
            envelope=envelope,
            estimator_input=estimator_input,
            order_mode=mode,
            mbc=proto.rows(1),
            **ap_opts,
        )

    def new_actuator(initial):
        return ActuatorModel(initial_rad=initial, **act_opts)

    out = fly(
        sc,
        p,
        x0,
        new_autopilot,
        lambda: new_actuator(tr.delta),
        new_actuator,
        lambda x, t: sense(p, x, t),
        period_s,
        substeps,
        record_status,
    )
    Ts = period_s
    ts, X, D, U, R = out["t"], out["X"], out["D"], out["U"], out["R"]
    modes, fault_log, accepted_events, rejections, wall = (
        out["modes"],
        out["fault_log"],
        out["orders"],
        out["rejections"],
        out["wall_s"],
    )
    heading = np.unwrap(X[:, 0])
    meta = {
        "scenario": sc.name,
        "speed_kt": spd,
        "plant": plant if isinstance(plant, str) else repr(plant),
        "period_s": Ts,
        "substeps": substeps,
        "estimator_input": estimator_input,
        "schedule": schedule_name or "given",
        "order_mode": mode,
        "source": "sub_autopilot.sil.batch",
        "wall_s": wall,
        "x_real_time": sc.duration_s / wall if wall else math.inf,
        "actuator_rejected": out["actuator"].status.rejected_count,
        "order_rejections": rejections,
    }
    if record_status:
        meta["mode"] = ["dead" if m is None else m for m in modes]
        meta["fault_log"] = fault_log
    return Run(
        t=ts,
        heading=heading,
        depth=X[:, 1] * FT,
        speed=X[:, 2] * FT,
        surfaces=D,
        commands_t=ts.copy(),
        commands=U,
        heading_reference=R[:, 0],
        depth_reference=R[:, 1] * FT,
        orders=accepted_events,
        meta=meta,
        pitch=X[:, 3].copy(),
    )


def fly(sc, plant, x0, new_autopilot, new_actuator, restart_actuator, sense_fn, period_s, substeps, record_status):
    """THE batch loop, for one vehicle or N vehicles at once (:func:`run`, :func:`~.fleet.run_fleet`).

    One period per sample ``t_k = k Ts`` in the lockstep order (:mod:`.lockstep`): node kills and
    restarts, order delivery, (1) sense (``sense_fn(x, t)``), the topic faults on the
    controller's inputs, (2) control, the command faults, (3) actuate (jams from the period
    that starts at ``t``), (4) integrate (:func:`~.lockstep.integrate_period`).  The state ``x0``
    is (n,) for one vehicle or (N, n) for N; ``new_autopilot()`` builds the controller (again
    after a restart), ``new_actuator()`` the first actuator and ``restart_actuator(actual)`` a
    restarted one.  Returns a dict of the sampled series (thesis units), the accepted orders,
    the rejections, the modes and the fault log.
    """
    Ts = period_s
    n_steps = int(round(sc.duration_s / Ts))
    K = n_steps + 1
    ts = np.arange(K) * Ts
    x = np.array(x0, dtype=float)
    bshape = x.shape[:-1]  # () for one vehicle, (N,) for N
    X = np.empty((K,) + bshape + (4,))  # psi, z, u, theta
    D = np.empty((K,) + bshape + (3,))
    U = np.full((K,) + bshape + (3,), np.nan)
    R = np.full((K,) + bshape + (2,), np.nan)
    modes, fault_log, last_faults = [], [], ()
    orders = sorted(sc.orders, key=lambda o: o.t)
    injected = sorted((f for f in sc.faults if f.kind == "order"), key=lambda f: f.t)
    kills = [f for f in sc.faults if f.kind == "kill"]
    oi = ii = 0
    last_order_msg = {"heading": None, "depth": None}
    accepted_events = []
    rejections = []  # (t, reason) of every rejected order
    autopilot = new_autopilot()
    actuator = new_actuator()
    delta = actuator.actual
    # Topic faults and jams: the core the graph's nodes use too (sub_autopilot.sil.faults), on
    # (3,) or (3, N) deflections.
    inj = FaultInjector(sc.faults, Ts, initial_actual=delta.T.copy(), initial_command=delta.T.copy())
    u_delivered = delta.copy()  # last command delivered to the actuator
    dead_until = {"controller": None, "actuator": None}
    eps = 1e-9
    started = set()  # (what, id(fault)) already triggered
    wall0 = time.perf_counter()
    for k in range(K):
        t = k * Ts
        # Speed profile: the shaft speed command.
        if sc.speed_profile:
            x = plant.set_speed_command(x, sc.speed_command_kt(t))
        # Node kills and restarts.
        for f in kills:
            if t >= f.t - eps and ("kill", id(f)) not in started:  # first sample at or after t_s
                started.add(("kill", id(f)))
                dead_until[f.node] = math.inf if f.restart_after_s is None else f.t + f.restart_after_s
                if f.node == "controller":
                    autopilot = None
            du = dead_until[f.node]
            if du is not None and t >= du - eps:
                dead_until[f.node] = None
                if f.node == "controller":
                    autopilot = new_autopilot()
                    for o in (last_order_msg["heading"], last_order_msg["depth"]):
                        if o is not None:
                            res = autopilot.submit(o, t)
                            if not res.accepted:
                                rejections.append((t, res.reason))
                else:
                    jammed = [(i, a) for i, a in enumerate(actuator.jams) if a is not None]
                    actuator = restart_actuator(actuator.actual)
                    for i, a in jammed:
                        actuator.jam(i, a)
        # Orders (valid scenario orders and injected raw ones) reach the controller.
        due = []
        while oi < len(orders) and orders[oi].t <= t + eps:
            due.append(orders[oi])
            oi += 1
        while ii < len(injected) and injected[ii].t <= t + eps:
            due.append(injected[ii].order)
            ii += 1
        for o in due:
            last_order_msg[o.kind] = o
            if autopilot is not None:
                res = autopilot.submit(o, t)
                if res.accepted:
                    accepted_events.append(_order_event(o))
                else:
                    rejections.append((t, res.reason))
        # (1) sense, with measurement faults; the controller's feedback is the lag output.
        y = sense_fn(x, t)
        y_seen, d_seen = inj.controller_view(
            t, y, actuator.lag_output.T, actual_missing=dead_until["actuator"] is not None
        )
        # (2) control.
        if autopilot is not None:
            u, st = autopilot.step(t, y_seen, actuator.lag_output if d_seen is None else d_seen.T)
        else:
            u, st = u_delivered, None
        # Command faults, then (3) actuate.
        u_seen = inj.command_view(t, u.T).T
        u_delivered = u_seen
        # Record sample k.
        X[k, ..., 0], X[k, ..., 1], X[k, ..., 2], X[k, ..., 3] = x[..., 8], x[..., 9], x[..., 0], x[..., 7]
        D[k] = delta
        U[k] = u_seen
        if st is not None:
            R[k, ..., 0], R[k, ..., 1] = st.heading_reference_unwrapped_rad, st.depth_reference_ft
            if record_status:
                modes.append(st.mode)
                if st.faults != last_faults:
                    fault_log.append((t, st.faults))
                    last_faults = st.faults
        elif record_status:
            modes.append(None)  # the controller is dead
            if last_faults != ("controller dead",):
                last_faults = ("controller dead",)
                fault_log.append((t, last_faults))
        if k == n_steps:
            break
        if dead_until["actuator"] is not None:
            d_next = delta.copy()
        else:
            # Jams act from the period that starts at t: the controller's feedback at t is the
            # physical deflection delta_k (what the plant integrates from); the jammed surface
            # shows from delta_{k+1} on -- the same instant as in the node graph, where the
            # actuator node jams before stepping the period (sub_autopilot.sil.faults).
            inj.apply_jams(t, actuator)
            d_next = actuator.step(u_seen, Ts)
        # (4) integrate.
        x = integrate_period(plant, t, x, delta, d_next, Ts, substeps)
        delta = np.asarray(d_next, dtype=float)
    return {
        "t": ts,
        "X": X,
        "D": D,
        "U": U,
        "R": R,
        "modes": modes,
        "fault_log": fault_log,
        "orders": accepted_events,
        "rejections": rejections,
        "wall_s": time.perf_counter() - wall0,
        "actuator": actuator,
    }
