"""The batch runner for N vehicles at once: one scenario, one speed, N (perturbed) vehicles.

:func:`run_fleet` runs THE batch loop (:func:`sub_autopilot.sil.batch.fly`, the loop
:func:`~sub_autopilot.sil.batch.run` runs for one vehicle) on (N, n) states with the same cores
at N: the plant (:class:`sub_sim.plant.NonlinearFleet`, the same equations), the lockstep period
(:func:`sub_autopilot.sil.lockstep.integrate_period`, the same RK4 code), the actuator
(:class:`sub_autopilot.actuator.ActuatorModel` with (N, 3) deflections), the autopilot
(:class:`sub_autopilot.autopilot.FleetAutopilot`, of which the scalar ``Autopilot`` is N = 1) and
the scenario's faults (:class:`~sub_autopilot.sil.faults.FaultInjector`, on (3, N) deflections;
a node kill kills that node of every vehicle).  Row ``i`` equals ``batch.run`` of vehicle ``i``
alone (``test/unit/test_fleet.py``, 1e-9).

Per-vehicle inputs: the vehicle (coefficients), the current (north, east) and the seed of the
sensor noise; the scenario gives the orders, faults, noise levels and speed.  The nonlinear
plant only (the linear thesis models are the scalar batch's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sub_sim.units import FT, fps_to_kt, kt_to_fps, wrap_angle

from ..analysis.run import Run
from ..autopilot import MODE_CODES, FleetAutopilot, FleetMeasurement
from ..orders import Envelope
from .batch import _schedule, checked_run, compensator_prototype, fly

__all__ = ["FleetRun", "run_fleet", "NoiseStream"]

_MODES = {v: k for k, v in MODE_CODES.items()}
_MODES[-1] = "dead"  # the controller is dead (a kill fault)


class NoiseStream:
    """Per-vehicle seeded sensor noise, drawn in blocks: the numbers each vehicle's own
    :class:`sub_sim.environment.Environment` (seed, noise levels) would draw, call by call."""

    def __init__(self, seeds, noise_psi_rad, noise_z_ft, block=256):
        self.sp, self.sz = float(noise_psi_rad), float(noise_z_ft)
        self.k = int(self.sp > 0.0) + int(self.sz > 0.0)
        self.rngs = [np.random.default_rng(int(s)) for s in seeds]
        self.block = int(block)
        self._buf = None
        self._pos = self.block

    def next(self):
        """(N, 2) noise (heading rad, depth ft) of the next measurement."""
        n = len(self.rngs)
        out = np.zeros((n, 2))
        if self.k == 0:
            return out
        if self._pos >= self.block:
            self._buf = np.stack([g.standard_normal((self.block, self.k)) for g in self.rngs], axis=1)
            self._pos = 0
        draw = self._buf[self._pos]
        self._pos += 1
        j = 0
        if self.sp > 0.0:
            out[:, 0] = self.sp * draw[:, j]
            j += 1
        if self.sz > 0.0:
            out[:, 1] = self.sz * draw[:, j]
        return out


@dataclass
class FleetRun:
    """Time series of N runs, thesis units: (K,) times and (K, N[, 3]) arrays."""

    t: np.ndarray
    heading_rad: np.ndarray
    depth_ft: np.ndarray
    speed_fps: np.ndarray
    pitch_rad: np.ndarray
    surfaces: np.ndarray
    commands: np.ndarray
    heading_reference: np.ndarray
    depth_reference_ft: np.ndarray
    mode: np.ndarray
    orders: list
    meta: dict

    @property
    def n_vehicles(self) -> int:
        return self.heading_rad.shape[1]

    def run(self, i) -> Run:
        """Vehicle ``i`` as a :class:`~sub_autopilot.analysis.run.Run` (SI), like ``batch.run`` returns."""
        meta = dict(self.meta)
        meta["mode"] = [_MODES[int(m)] for m in self.mode[:, i]]
        return Run(
            t=self.t.copy(),
            heading=np.unwrap(self.heading_rad[:, i]),
            depth=self.depth_ft[:, i] * FT,
            speed=self.speed_fps[:, i] * FT,
            surfaces=self.surfaces[:, i].copy(),
            commands_t=self.t.copy(),
            commands=self.commands[:, i].copy(),
            heading_reference=self.heading_reference[:, i].copy(),
            depth_reference=self.depth_reference_ft[:, i] * FT,
            orders=list(self.orders),
            meta=meta,
            pitch=self.pitch_rad[:, i].copy(),
        )


def run_fleet(
    scenario,
    vehicles,
    speed_kt=None,
    current_fps=None,
    seeds=None,
    period_s=0.1,
    substeps=1,
    schedule=None,
    order_mode="shaped",
    autopilot_options=None,
    actuator_options=None,
    vortex=False,
) -> FleetRun:
    """Run ``scenario`` for every vehicle of ``vehicles`` at once (see the module docstring).

    Parameters
    ----------
    scenario : Scenario, str or path
    vehicles : sequence of Vehicle
        N vehicles (e.g. perturbed copies of the project's vehicle).
    speed_kt : float or None
        Initial speed (default the scenario's); every vehicle starts trimmed at it.
    current_fps : (N, 2) array or None
        Current (north, east) per vehicle, ft/s; None: the scenario's, for all.
    seeds : (N,) ints or None
        Sensor-noise seed per vehicle; None: the scenario's seed, for all.
    period_s, substeps, schedule, order_mode, autopilot_options, actuator_options
        As :func:`sub_autopilot.sil.batch.run` (``schedule`` default ``"plant"``).
    """
    from sub_sim.plant import NonlinearFleet  # noqa: PLC0415

    from ..actuator import ActuatorModel  # noqa: PLC0415

    sc, spd, n_steps = checked_run(
        scenario, speed_kt, period_s, "the fleet runner", "use the scalar batch (sub-sil batch) or the ROS runner"
    )
    vehicles = list(vehicles)
    nv = len(vehicles)
    if current_fps is None:
        current_fps = np.tile([kt_to_fps(sc.current_north_kt), kt_to_fps(sc.current_east_kt)], (nv, 1))
    current_fps = np.asarray(current_fps, dtype=float).reshape(nv, 2)
    seeds = np.full(nv, sc.seed, dtype=np.int64) if seeds is None else np.asarray(seeds, dtype=np.int64)
    p = NonlinearFleet(vehicles, vortex=vortex, current_fps=current_fps)
    schedule = _schedule("plant" if schedule is None else schedule)
    x0, d0 = p.trim(spd)
    x0[:, 8] = sc.initial_heading_rad
    x0[:, 9] = sc.initial_depth_ft
    ap_opts = dict(autopilot_options or {})
    mode = ap_opts.pop("order_mode", order_mode)
    envelope = Envelope(min_depth_ft=sc.min_depth_ft, max_depth_ft=sc.max_depth_ft)
    proto = compensator_prototype(schedule, period_s)
    act_opts = dict(actuator_options or {})

    def new_autopilot():
        return FleetAutopilot(
            nv, schedule, period_s=period_s, envelope=envelope, order_mode=mode, mbc=proto.rows(nv), **ap_opts
        )

    def new_actuator(initial):
        return ActuatorModel(initial_rad=initial, **act_opts)

    noise = NoiseStream(seeds, sc.noise_heading_rad, sc.noise_depth_ft)

    def sense(x, t):
        nz = noise.next()
        return FleetMeasurement(
            t=t, heading_rad=wrap_angle(x[:, 8] + nz[:, 0]), depth_ft=x[:, 9] + nz[:, 1], speed_kt=fps_to_kt(x[:, 0])
        )

    out = fly(sc, p, x0, new_autopilot, lambda: new_actuator(d0), new_actuator, sense, period_s, substeps, True)
    wall = out["wall_s"]
    Ts = period_s
    X, M = out["X"], out["modes"]
    mode_codes = np.array([np.full(nv, -1, dtype=np.int8) if m is None else m for m in M], dtype=np.int8)
    accepted, rejections = out["orders"], out["rejections"]
    meta = {
        "scenario": sc.name,
        "speed_kt": spd,
        "plant": "nonlinear",
        "period_s": Ts,
        "substeps": substeps,
        "order_mode": mode,
        "source": "sub_autopilot.sil.fleet",
        "n_vehicles": nv,
        "wall_s": wall,
        "x_real_time_aggregate": nv * sc.duration_s / wall if wall else math.inf,
        "actuator_rejected": out["actuator"].status.rejected_count,
        "order_rejections": rejections,
    }
    return FleetRun(
        t=out["t"],
        heading_rad=X[:, :, 0],
        depth_ft=X[:, :, 1],
        speed_fps=X[:, :, 2],
        pitch_rad=X[:, :, 3],
        surfaces=out["D"],
        commands=out["U"],
        heading_reference=out["R"][:, :, 0],
        depth_reference_ft=out["R"][:, :, 1],
        mode=mode_codes,
        orders=accepted,
        meta=meta,
    )
