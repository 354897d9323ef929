"""Measurement plausibility, innovation detectors and the envelope trigger (a pure core).

One :func:`monitor_step` per controller period judges what the autopilot is about to use.
Every function works elementwise on numpy arrays: a scalar vehicle (shape ``()``) and N
vehicles advanced together (shape ``(N,)``) run the same code, with no per-vehicle Python
branching (masks and :func:`numpy.where`); the state is a :class:`MonitorState` of arrays.

Gates (physically impossible readings; the sample is not used -- the autopilot treats it as a
bad measurement, its safe-state path -- and a named fault is reported):

* ``depth_range``: depth above the surface by more than ``surface_tolerance_ft`` or deeper than
  ``crush_depth_ft``;
* ``depth_jump``: ``|z - z_last| > 1.1 U (t - t_last) + margin`` against the last accepted
  sample (``U`` the last plausible speed: the depth cannot change faster than the vehicle moves
  through the water; the bound grows with the time since, so a true reading is never locked
  out for longer than it takes the vehicle to get there);
* ``heading_jump``: the same with the turn-rate bound (the difference wrapped);
* ``speed``: below ``min_speed_kt`` (a negative speed) or above ``max_speed_kt``; only the speed
  is not used (the schedule holds its last valid speed, as for a non-finite speed);
* ``stamp_backwards``: a stamp earlier than the last accepted one.

Detectors (possible but wrong; on the estimator's own residual, the MBC's depth innovation):

* ``innovation_step``: ``mean(nu[-W:]) - 2 mean(nu[-2W:-W]) + mean(nu[-3W:-2W])`` beyond
  ``step_threshold_ft`` (a second difference: blind to a linear trend)
  (a step in the depth reading); it restarts whenever the autopilot was not tracking and
  waits ``settle_samples`` after a (re-)initialization, whose innovation decays from ``-e``;
* ``innovation_drift``: in steady flight (tracking, the references at rest for
  ``drift_rest_samples`` with the boat on them), the change of the innovation's moving average
  (``drift_samples``) over the last ``drift_span_samples`` beyond ``drift_threshold_ft`` (a
  drifting reading moves the innovation by rate x the filter's time constant; latched);
* ``stuck``: heading and depth bit-identical with advancing stamps for ``samples`` periods
  while the references and the actual surfaces moved (a vehicle driven after a moving
  reference moves);
* ``frozen_feedback``: the three actual deflections bit-identical for ``samples`` periods while
  the actuator model says they should have moved (``sum min(a Ts |u - d|, R Ts)``).

Envelope: ``depth_ft > max_depth_ft + depth_overshoot_ft`` or a dive steeper than
``pitch_limit`` starts the recovery; it ends when the depth is back within ``max_depth_ft`` and
the dive is ``pitch_hysteresis`` inside the limit.  The autopilot measures no pitch: the angle
judged is the flight-path angle ``asin(climb rate / U)`` from the least-squares depth rate of the
last 2 s of plausible samples (pitch = path angle + angle of attack, a few degrees at most in
the matrix runs); the compensator's internal pitch is not used (it is not a state estimate:
after a re-initialization it reads tens of degrees).  The limits come from ``config/criteria/envelope.yaml``,
the file the analysis criteria take the pitch limit and the allowed overshoot from.

Thresholds, their provenance: ``config/monitor.yaml``; figures: docs/safety.md.
Units: ft, ft/s, rad, rad/s, kt, s.  No ROS import, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .masks import all_, any_
import yaml

__all__ = [
    "FAULTS",
    "GATES",
    "MonitorConfig",
    "MonitorState",
    "MonitorResult",
    "load_monitor_config",
    "monitor_step",
    "fault_names",
]

#: Fault bits of :attr:`MonitorResult.code` (names as reported in ``Status.faults``).
FAULTS = (
    "depth_range",
    "depth_jump",
    "heading_jump",
    "speed",
    "stamp_backwards",
    "innovation_step",
    "stuck",
    "frozen_feedback",
    "envelope",
    "innovation_drift",
)
BIT = {n: 1 << i for i, n in enumerate(FAULTS)}
#: The gates: a sample with one of these is not used.
GATES = ("depth_range", "depth_jump", "heading_jump", "stamp_backwards")
GATE_MASK = sum(BIT[n] for n in GATES)
_I = {n: i for i, n in enumerate(FAULTS)}  # column of each fault in the step's flag array
_GATE_COLS = [_I[n] for n in GATES]
_BITS = np.array([BIT[n] for n in FAULTS], dtype=np.int64)

FORMAT = "sub_autopilot.monitor/1"
KT_FPS = 1852.0 / 3600.0 / 0.3048  # ft/s per kt
#: Samples of the least-squares depth rate behind the climb angle (2 s at 0.1 s: its noise with
#: 0.5 ft RMS depth noise is 0.19 ft/s, 1.3 deg of path angle at 5 kt).
CLIMB_SAMPLES = 20


@dataclass(frozen=True)
class MonitorConfig:
    """Thresholds (core units; see ``config/monitor.yaml`` for each number's provenance)."""

    enabled: bool = True  # False: every check off (for "before" comparisons, bench_detectors)
    surface_tolerance_ft: float = 5.0
    crush_depth_ft: float = 1500.0
    depth_rate_speed_factor: float = 1.1
    depth_jump_margin_ft: float = 6.0
    max_turn_rate_rad_s: float = math.radians(10.0)
    heading_jump_margin_rad: float = math.radians(1.0)
    min_speed_kt: float = -0.5
    max_speed_kt: float = 40.0
    window: int = 15
    step_threshold_ft: float = 2.2
    settle_samples: int = 100
    drift_rest_samples: int = 300
    drift_samples: int = 50
    drift_span_samples: int = 200
    drift_threshold_ft: float = 0.6
    drift_heading_error_rad: float = math.radians(1.0)
    drift_depth_error_ft: float = 2.0
    stuck_samples: int = 10
    stuck_reference_motion_ft: float = 0.3
    stuck_reference_motion_rad: float = math.radians(0.2)
    stuck_surface_motion_rad: float = math.radians(0.1)
    frozen_samples: int = 10
    frozen_expected_motion_rad: float = math.radians(0.5)
    pitch_limit_rad: float = math.radians(15.0)
    depth_overshoot_ft: float = 20.0
    pitch_hysteresis_rad: float = math.radians(5.0)
    rise_sternplane_rad: float = math.radians(-20.0)
    rise_fairwater_rad: float = math.radians(-20.0)
    recovery_climb_rad: float = math.radians(5.0)
    recovery_gain: float = 2.0


def _config_path(kind, name):
    from sub_sim.config_data import config_file  # noqa: PLC0415

    return Path(config_file(kind, name, must_exist=False))


def _num(doc, path, key, section):
    try:
        v = doc[section][key]
    except (KeyError, TypeError):
        raise ValueError(f"{path}: {section}.{key}: missing") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ValueError(f"{path}: {section}.{key}: must be a finite number, got {v!r}")
    return float(v)


def _band_value(doc, path, table):
    try:
        return float(doc["tables"][table]["bands"][0]["value"])
    except (KeyError, IndexError, TypeError, ValueError):
        raise ValueError(f"{path}: tables.{table}: missing (one band with a value)") from None


def load_monitor_config(path=None, envelope_path=None) -> MonitorConfig:
    """``config/monitor.yaml`` (thresholds) + ``config/criteria/envelope.yaml`` (pitch limit,
    allowed depth overshoot); ``ValueError`` naming the file and key on a bad value."""
    p = Path(path) if path is not None else _config_path("", "monitor.yaml")
    e = Path(envelope_path) if envelope_path is not None else _config_path("criteria", "envelope.yaml")
    docs = []
    for q in (p, e):
        try:
            docs.append(yaml.safe_load(q.read_text(encoding="utf-8")))
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"cannot read {q}: {exc}") from None
    d, env = docs
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise ValueError(f"{p}: not a monitor file (format must be {FORMAT!r})")
    g = lambda k: _num(d, p, k, "gates")  # noqa: E731
    cfg = MonitorConfig(
        surface_tolerance_ft=g("surface_tolerance_ft"),
        crush_depth_ft=g("crush_depth_ft"),
        depth_rate_speed_factor=g("depth_rate_speed_factor"),
        depth_jump_margin_ft=g("depth_jump_margin_ft"),
        max_turn_rate_rad_s=math.radians(g("max_turn_rate_deg_s")),
        heading_jump_margin_rad=math.radians(g("heading_jump_margin_deg")),
        min_speed_kt=g("min_speed_kt"),
        max_speed_kt=g("max_speed_kt"),
        window=int(_num(d, p, "window", "innovation")),
        step_threshold_ft=_num(d, p, "step_threshold_ft", "innovation"),
        settle_samples=int(_num(d, p, "settle_samples", "innovation")),
        drift_rest_samples=int(_num(d, p, "rest_samples", "drift")),
        drift_samples=int(_num(d, p, "samples", "drift")),
        drift_span_samples=int(_num(d, p, "span_samples", "drift")),
        drift_threshold_ft=_num(d, p, "threshold_ft", "drift"),
        drift_heading_error_rad=math.radians(_num(d, p, "heading_error_deg", "drift")),
        drift_depth_error_ft=_num(d, p, "depth_error_ft", "drift"),
        stuck_samples=int(_num(d, p, "samples", "stuck")),
        stuck_reference_motion_ft=_num(d, p, "reference_motion_ft", "stuck"),
        stuck_reference_motion_rad=math.radians(_num(d, p, "reference_motion_deg", "stuck")),
        stuck_surface_motion_rad=math.radians(_num(d, p, "surface_motion_deg", "stuck")),
        frozen_samples=int(_num(d, p, "samples", "frozen_feedback")),
        frozen_expected_motion_rad=math.radians(_num(d, p, "expected_motion_deg", "frozen_feedback")),
        pitch_limit_rad=math.radians(_band_value(env, e, "pitch_limit_deg")),
        depth_overshoot_ft=_band_value(env, e, "depth_overshoot_ft"),
        pitch_hysteresis_rad=math.radians(_num(d, p, "pitch_hysteresis_deg", "recovery")),
        rise_sternplane_rad=math.radians(_num(d, p, "rise_sternplane_deg", "recovery")),
        rise_fairwater_rad=math.radians(_num(d, p, "rise_fairwater_deg", "recovery")),
        recovery_climb_rad=math.radians(_num(d, p, "climb_deg", "recovery")),
        recovery_gain=_num(d, p, "gain_deg_per_deg", "recovery"),
    )
    if min(cfg.window, cfg.stuck_samples, cfg.frozen_samples, cfg.drift_samples, cfg.drift_span_samples) < 1:
        raise ValueError(f"{p}: window and samples must be >= 1")
    if (
        cfg.drift_rest_samples < cfg.settle_samples
        or min(cfg.drift_threshold_ft, cfg.drift_heading_error_rad, cfg.drift_depth_error_ft) <= 0
    ):
        raise ValueError(
            f"{p}: drift: rest_samples >= innovation.settle_samples, threshold and error bounds > 0 needed"
        )
    if not (cfg.surface_tolerance_ft >= 0 and cfg.crush_depth_ft > 0 and cfg.depth_rate_speed_factor > 0):
        raise ValueError(f"{p}: gates: tolerance >= 0, crush depth and depth rate > 0 needed")
    return cfg


_DEFAULT = []


def default_monitor_config() -> MonitorConfig:
    """The shipped configuration, read once per process."""
    if not _DEFAULT:
        _DEFAULT.append(load_monitor_config())
    return _DEFAULT[0]


class MonitorState:
    """The monitor's memory, arrays of ``shape`` (``()`` for one vehicle, ``(N,)`` for N)."""

    def __init__(self, cfg: MonitorConfig, shape=()):
        self.cfg = cfg
        self.shape = tuple(shape)
        z = lambda: np.zeros(self.shape)  # noqa: E731
        self.t_ok = np.full(self.shape, -np.inf)  # stamp of the last accepted sample
        self.z_ok = np.full(self.shape, np.nan)  # its depth, ft
        self.psi_ok = np.full(self.shape, np.nan)  # its heading, rad
        self.spd_ok = np.full(self.shape, np.nan)  # last plausible speed, kt
        self.buf = np.zeros(self.shape + (3 * cfg.window,))  # innovation ring (oldest first)
        self.n_buf = z()  # valid samples in the ring
        self.stuck_n = z()
        self.stuck_ref_z = z()  # reference motion accumulated while stuck, ft
        self.stuck_ref_psi = z()  # rad
        self.stuck_surf = z()  # actual-deflection motion accumulated while stuck, rad
        self.prev_z = np.full(self.shape, np.nan)
        self.prev_psi = np.full(self.shape, np.nan)
        self.prev_t = np.full(self.shape, np.nan)
        self.prev_ref = np.full(self.shape + (2,), np.nan)  # (heading rad, depth ft) last step
        self.frozen_n = z()
        self.frozen_motion = np.zeros(self.shape + (3,))
        self.prev_delta = np.full(self.shape + (3,), np.nan)
        self.zbuf = np.zeros(self.shape + (CLIMB_SAMPLES,))  # accepted new depths, oldest first
        self.tbuf = np.zeros(self.shape + (CLIMB_SAMPLES,))  # their stamps
        self.n_z = z()
        self.step_latched = np.zeros(self.shape, dtype=bool)
        self.rest_n = z()  # samples of steady flight (drift test)
        self.level = z()  # moving average of the depth innovation, ft
        self.lbuf = np.zeros(self.shape + (cfg.drift_span_samples + 1,))  # its last values, oldest first
        self.drift_latched = np.zeros(self.shape, dtype=bool)
        self.recovery = np.zeros(self.shape, dtype=bool)
        self.stuck_active = False  # some stuck counter may be non-zero
        self.frozen_active = False  # some frozen counter may be non-zero


@dataclass
class MonitorResult:
    """Per-vehicle outcome of one :func:`monitor_step` (arrays of the state's shape)."""

    code: np.ndarray  # int bit field of FAULTS acting this step
    use_measurement: np.ndarray  # bool: heading and depth may be used
    use_speed: np.ndarray  # bool: the speed may be used
    use_feedback: np.ndarray  # bool: the actual deflections may be used
    step_statistic_ft: np.ndarray
    drift_statistic_ft: np.ndarray  # change of the innovation level over the span (0: not judged)
    recovery: np.ndarray  # bool: the envelope recovery is (still) in charge
    climb_angle_rad: np.ndarray  # flight-path angle from the depth rate (+ climbing); NaN: unknown


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


#: Weights of the step statistic over the innovation ring (oldest first): +1/W on the oldest
#: window, -2/W on the middle one, +1/W on the newest (one dot product per step).
_STEP_WEIGHTS = {}


def _step_weights(W):
    w = _STEP_WEIGHTS.get(W)
    if w is None:
        w = _STEP_WEIGHTS[W] = np.concatenate([np.full(W, 1.0 / W), np.full(W, -2.0 / W), np.full(W, 1.0 / W)])
    return w


def _push(buf, v, mask, every):
    """Shift the ring ``buf`` (..., L) one sample left and append ``v`` where ``mask`` (in place)."""
    if every:
        buf[..., :-1] = buf[..., 1:]
        buf[..., -1] = v
    elif any_(mask):
        vals = np.broadcast_to(np.asarray(v, dtype=float), mask.shape)[mask]
        buf[mask] = np.concatenate([buf[mask][..., 1:], vals[..., None]], axis=-1)


def monitor_step(
    state: MonitorState,
    t_meas,
    heading_rad,
    depth_ft,
    speed_kt,
    *,
    fresh,
    ref=None,
    innovation_ft=None,
    tracking=None,
    delta=None,
    expected_motion_rad=None,
    pitch_rad=None,
    max_depth_ft=None,
):
    """Judge one period's inputs; updates ``state`` in place.  All arguments broadcast to
    ``state.shape`` (the last axis of ``ref`` (2), ``delta`` and ``expected_motion_rad`` (3)).

    Parameters
    ----------
    t_meas, heading_rad, depth_ft, speed_kt : the measurement (s, rad, ft, kt), finite where
        ``fresh``; ``fresh`` (bool): a usable sample this period (finite, not stale).
    ref : (..., 2) references (heading rad, depth ft) of this period, or None.
    innovation_ft : depth innovation of the last MBC update, used where ``tracking``.
    delta : (..., 3) actual deflections as received, rad; ``expected_motion_rad`` (..., 3):
        how far the actuator model says they move this period from the last ones.
    pitch_rad : estimated pitch, rad; ``max_depth_ft``: the order envelope's deepest depth.

    The per-vehicle arithmetic is elementwise; a detector whose trigger (a repeated reading, a
    repeated deflection) holds for no vehicle takes its reset path for all at once, which is
    what the elementwise update gives there (the same numbers, fewer array operations).
    """
    cfg = state.cfg
    shp = state.shape
    if not cfg.enabled:
        ones, zero = np.ones(shp, dtype=bool), np.zeros(shp)
        return MonitorResult(np.zeros(shp, dtype=np.int64), ones, ones, ones, zero, zero, ~ones, zero + np.nan)

    def bc(v, dt=float, tail=()):
        s = shp + tail
        if type(v) is np.ndarray and v.shape == s and v.dtype == dt:
            return v  # already the state's shape (the autopilot passes (N,) arrays)
        a = np.asarray(v, dtype=dt)
        if a.ndim:
            return np.broadcast_to(a, s)
        out = np.empty(s, dtype=dt)  # np.full, at a quarter of its cost
        out.fill(a)
        return out

    fresh = bc(fresh, bool)
    all_fresh = all_(fresh)
    t_in = float(t_meas) if np.ndim(t_meas) == 0 else bc(t_meas)
    if all_fresh:  # the usual case: no masking of the inputs
        t, psi, z = t_in, bc(heading_rad), bc(depth_ft)
    else:
        t = np.where(fresh, t_in, 0.0)
        psi = np.where(fresh, bc(heading_rad), 0.0)
        z = np.where(fresh, bc(depth_ft), 0.0)
    spd = bc(speed_kt)
    flags = np.zeros(shp + (len(FAULTS),), dtype=bool)  # the fault bits of this step

    # ---- gates
    seen = state.t_ok > -np.inf
    dt = np.where(seen, t - state.t_ok, 0.0)
    rng = (z < -cfg.surface_tolerance_ft) | (z > cfg.crush_depth_ft)
    dtp = np.maximum(dt, 0.0)
    # |zdot| <= the speed through the water (the last plausible one; unknown: the largest plausible).
    spd_ok = state.spd_ok
    u_fps = (cfg.depth_rate_speed_factor * KT_FPS) * np.abs(np.where(spd_ok == spd_ok, spd_ok, cfg.max_speed_kt))
    zjump = np.abs(z - state.z_ok) > u_fps * dtp + cfg.depth_jump_margin_ft
    hjump = np.abs(_wrap(psi - state.psi_ok)) > cfg.max_turn_rate_rad_s * dtp + cfg.heading_jump_margin_rad
    gate = fresh & seen
    flags[..., _I["depth_range"]] = fresh & rng
    flags[..., _I["stamp_backwards"]] = gate & (dt < -1e-9)
    flags[..., _I["depth_jump"]] = gate & zjump & ~rng
    flags[..., _I["heading_jump"]] = gate & hjump
    spd_fin = np.isfinite(spd)
    bad_speed = spd_fin & ((spd < cfg.min_speed_kt) | (spd > cfg.max_speed_kt))
    flags[..., _I["speed"]] = bad_speed
    state.spd_ok = np.where(spd_fin & ~bad_speed, spd, spd_ok)
    accepted = fresh & ~flags[..., _GATE_COLS].any(axis=-1)
    all_accepted = all_(accepted)
    if all_accepted:
        state.t_ok = bc(t).copy() if type(t) is np.ndarray else bc(t)
        state.z_ok, state.psi_ok = z.copy(), psi.copy()
    else:
        state.t_ok = np.where(accepted, t, state.t_ok)
        state.z_ok = np.where(accepted, z, state.z_ok)
        state.psi_ok = np.where(accepted, psi, state.psi_ok)

    # ---- stuck: bit-identical values, advancing stamp, while the references move
    still = False  # the references did not move this step (the drift test's steady flight)
    if ref is not None:
        r = bc(ref, tail=(2,))
        still = (np.abs(r - state.prev_ref) <= 1e-9).all(axis=-1)
        same = accepted & (z == state.prev_z) & (psi == state.prev_psi) & (t > state.prev_t)
        if any_(same):
            pr = state.prev_ref
            dref = np.where(np.isfinite(pr), np.abs(r - pr), 0.0)
            dref[..., 0] = np.abs(_wrap(np.where(np.isfinite(pr[..., 0]), r[..., 0] - pr[..., 0], 0.0)))
            state.stuck_n = np.where(same, state.stuck_n + 1, 0)
            state.stuck_ref_psi = np.where(same, state.stuck_ref_psi + dref[..., 0], 0.0)
            state.stuck_ref_z = np.where(same, state.stuck_ref_z + dref[..., 1], 0.0)
            # The surfaces moved meanwhile (the vehicle was driven, yet its reading did not
            # answer).  Without it a boat whose surfaces never moved -- a simulated plant resting
            # exactly at its trim, or one whose actuator has not started -- reads bit-identical
            # values truly, and the safe hold (trim) this alarm commands would keep it so: the
            # alarm would never clear.
            if delta is not None:
                dd = np.abs(bc(delta, tail=(3,)) - state.prev_delta)
                moved = np.max(np.where(np.isfinite(dd), dd, 0.0), axis=-1)
            else:
                moved = np.zeros(shp)
            state.stuck_surf = np.where(same, state.stuck_surf + moved, 0.0)
            flags[..., _I["stuck"]] = (
                (state.stuck_n >= cfg.stuck_samples)
                & (
                    (state.stuck_ref_z > cfg.stuck_reference_motion_ft)
                    | (state.stuck_ref_psi > cfg.stuck_reference_motion_rad)
                )
                & (state.stuck_surf > cfg.stuck_surface_motion_rad)
            )
            state.stuck_active = True
        elif state.stuck_active:  # no repeated reading anywhere: every counter restarts
            for name in ("stuck_n", "stuck_ref_psi", "stuck_ref_z", "stuck_surf"):
                setattr(state, name, np.zeros(shp))
            state.stuck_active = False
        state.prev_ref = r.copy()
    if all_accepted:
        state.prev_z, state.prev_psi, state.prev_t = state.z_ok, state.psi_ok, state.t_ok
    else:
        state.prev_z = np.where(accepted, z, state.prev_z)
        state.prev_psi = np.where(accepted, psi, state.prev_psi)
        state.prev_t = np.where(accepted, t, state.prev_t)
    use_meas = accepted & ~flags[..., _I["stuck"]]

    # ---- frozen actual-deflection feedback
    use_fb = np.ones(shp, dtype=bool)
    if delta is not None:
        d = bc(delta, tail=(3,))
        rep = (d == state.prev_delta).all(axis=-1)
        if any_(rep):
            em = bc(expected_motion_rad if expected_motion_rad is not None else 0.0, tail=(3,))
            state.frozen_n = np.where(rep, state.frozen_n + 1, 0)
            state.frozen_motion = np.where(rep[..., None], state.frozen_motion + em, 0.0)
            frozen = (state.frozen_n >= cfg.frozen_samples) & (
                state.frozen_motion > cfg.frozen_expected_motion_rad
            ).any(axis=-1)
            flags[..., _I["frozen_feedback"]] = frozen
            use_fb = ~frozen
            state.frozen_active = True
        elif state.frozen_active:  # no repeated deflections anywhere: every counter restarts
            state.frozen_n = np.zeros(shp)
            state.frozen_motion = np.zeros(shp + (3,))
            state.frozen_active = False
        dfin = np.isfinite(d).all(axis=-1)
        state.prev_delta = d.copy() if all_(dfin) else np.where(dfin[..., None], d, state.prev_delta)

    # ---- innovation step test (latched)
    W = cfg.window
    trk = bc(False if tracking is None else tracking, bool)
    all_trk = all_(trk)
    if innovation_ft is not None:
        nu = bc(innovation_ft)
        _push(state.buf, nu, trk, all_trk)
        if not all_trk:
            state.buf[~trk] = 0.0
        state.n_buf = np.where(trk, state.n_buf + 1, 0)
    elif not all_trk:
        state.buf[~trk] = 0.0
        state.n_buf = np.where(trk, state.n_buf, 0)
    # Second difference of three window means: a step shows, a linear trend (a manoeuvre's slow
    # innovation, an oscillation after a re-initialization) does not.
    stat = state.buf @ _step_weights(W)
    stat = np.where(state.n_buf >= 3 * W + cfg.settle_samples, stat, 0.0)
    state.step_latched = state.step_latched | (np.abs(stat) > cfg.step_threshold_ft)
    flags[..., _I["innovation_step"]] = state.step_latched

    # ---- innovation drift test (latched): in steady flight -- tracking, the references at rest and
    # the boat on them -- the change of the innovation's moving average over the last span.  A
    # reading drifting at r ft/s moves the innovation to about r x the filter's 9 s time
    # constant within seconds, while the boat follows it; a true steady flight moves it slowly
    # (at most 0.39 ft per 20 s over the matrix, the slow settling after a turn; the 0.2 ft/s
    # drift: 1.47 ft; config/monitor.yaml).
    if innovation_ft is not None:
        first = state.n_buf <= 1  # the first tracking sample: the average starts at the sample
        state.level = np.where(first, nu, state.level + (nu - state.level) * (1.0 / cfg.drift_samples))
        _push(state.lbuf, state.level, None, True)
        # Steady flight begins on the references and lasts while they rest: a drift that takes the
        # boat off them (it follows the reading) does not end it.
        steady = trk & accepted & still
        n_judged = cfg.drift_rest_samples + cfg.drift_span_samples
        if ref is not None:
            steady = steady & (
                (state.rest_n >= n_judged)
                | (
                    (np.abs(_wrap(r[..., 0] - psi)) <= cfg.drift_heading_error_rad)
                    & (np.abs(r[..., 1] - z) <= cfg.drift_depth_error_ft)
                )
            )
        state.rest_n = np.where(steady, state.rest_n + 1, 0)
        judged = state.rest_n >= n_judged
        dstat = np.where(judged, state.level - state.lbuf[..., 0], 0.0)
        state.drift_latched = state.drift_latched | (np.abs(dstat) > cfg.drift_threshold_ft)
    else:
        state.rest_n = np.zeros(shp)
        dstat = np.zeros(shp)
    flags[..., _I["innovation_drift"]] = state.drift_latched

    # ---- climb angle: least-squares depth rate of the last accepted samples over the speed
    new = accepted & ((dt > 1e-9) | ~seen)  # a new sample (a repeated one is not)
    all_new = all_(new)
    _push(state.zbuf, z, new, all_new)
    _push(state.tbuf, t, new, all_new)
    state.n_z = np.where(new, state.n_z + 1, np.where(fresh & ~accepted, 0, state.n_z))
    tc = state.tbuf - state.tbuf.sum(axis=-1, keepdims=True) * (1.0 / CLIMB_SAMPLES)
    den = (tc * tc).sum(axis=-1)
    zdot = -(tc * state.zbuf).sum(axis=-1) / np.where(den > 0, den, np.nan)  # ft/s, + climbing
    u = KT_FPS * np.abs(state.spd_ok)  # NaN: unknown
    climb = np.arcsin(np.minimum(np.maximum(zdot / np.maximum(u, 1e-6), -1.0), 1.0))
    climb = np.where((state.n_z >= CLIMB_SAMPLES) & (climb == climb), climb, np.nan)

    # ---- envelope
    if max_depth_ft is not None:
        zl = np.where(np.isfinite(state.z_ok), state.z_ok, -np.inf)
        th = np.where(climb == climb, climb, 0.0)  # unknown: not judged
        zmax = max_depth_ft if np.ndim(max_depth_ft) == 0 else bc(max_depth_ft)
        # Depth beyond the envelope, or diving steeper than the pitch limit.
        enter = (zl > zmax + cfg.depth_overshoot_ft) | (th < -cfg.pitch_limit_rad)
        leave = (zl <= zmax) & (np.abs(th) < cfg.pitch_hysteresis_rad)
        state.recovery = enter | (state.recovery & ~leave)
        flags[..., _I["envelope"]] = state.recovery
    return MonitorResult(
        code=flags @ _BITS,
        use_measurement=use_meas,
        use_speed=~bad_speed,
        use_feedback=use_fb,
        step_statistic_ft=stat,
        drift_statistic_ft=dstat,
        recovery=state.recovery.copy(),
        climb_angle_rad=climb,
    )


def fault_names(code) -> tuple:
    """The names of the bits set in one (scalar) ``code``."""
    c = int(code)
    return tuple(n for n in FAULTS if c & BIT[n])
