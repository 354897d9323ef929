"""Linear closed-loop simulations of the compensated system (Milliken 1984, section 4.7).

The plant is the augmented linear model ``x' = A x + B u`` (its last two
states are the lag outputs, i.e. the surface deflections the thesis plots) and
the compensator is either the continuous MBC of eqs. 4.4-4.5 or the discrete,
scheduled :class:`sub_autopilot.mbc.DiscreteMBC`.  Errors fed to the
compensator are clipped to the error limits (section 4.7.3), which makes the
loop piecewise linear; the continuous loop is integrated with
:func:`scipy.integrate.solve_ivp`, the discrete one with the exact ZOH
transition of the plant.

Units: time s, psi rad, z ft, deflections rad (results also in degrees where named).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

__all__ = ["StepResult", "settling_time", "continuous_step", "discrete_step", "nonlinear_step", "ramp", "step_metrics"]


@dataclass
class StepResult:
    """Time histories of a simulated step.

    Attributes
    ----------
    t : (N,) ndarray
        Time, s.
    psi_rad, z_ft : (N,) ndarray
        Heading (rad) and depth (ft) deviations from the initial trim.
    sternplane_rad, rudder_rad : (N,) ndarray
        Lag outputs (surface deflections), rad.
    command_rad : (N, 2) ndarray
        Lag inputs (compensator output) [sternplane, rudder], rad.
    psi_step_rad, z_step_ft : float
        The references.
    """

    t: np.ndarray
    psi_rad: np.ndarray
    z_ft: np.ndarray
    sternplane_rad: np.ndarray
    rudder_rad: np.ndarray
    command_rad: np.ndarray
    psi_step_rad: float
    z_step_ft: float


def settling_time(t, y, target, band=0.1, start=0.0):
    """Time to reach and stay within ``band`` times ``|target - start|`` of ``target``, s.

    Returns 0 if always within the band, ``inf`` if not within it at the end.
    """
    t = np.asarray(t, float)
    err = np.abs(np.asarray(y, float) - target)
    tol = band * abs(target - start)
    outside = np.nonzero(err > tol)[0]
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k == len(t) - 1:
        return float("inf")
    # linear interpolation of the last crossing into the band
    e0, e1 = err[k], err[k + 1]
    frac = (e0 - tol) / (e0 - e1) if e0 != e1 else 0.0
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _clip(e, limits):
    if limits is None:
        return e
    return np.clip(e, -np.asarray(limits, float), np.asarray(limits, float))


def continuous_step(
    A, B, C, G, H, psi_step_rad=np.radians(10.0), z_step_ft=30.0, limits=None, t_end=300.0, dt=0.05
) -> StepResult:
    """Continuous compensated linear loop, simultaneous heading and depth steps at t = 0.

    Parameters
    ----------
    A, B, C, G, H : ndarray
        Augmented model and gains (n = 12).
    psi_step_rad, z_step_ft : float
        References (the thesis: 10 deg, 30 ft).
    limits : (psi_rad, z_ft) or None
        Error limits; the errors fed to the compensator are clipped to +-limits.
    t_end, dt : float
        Duration and output spacing, s.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    C = np.asarray(C, float)
    G = np.asarray(G, float)
    H = np.asarray(H, float)
    n = A.shape[0]
    r = np.array([psi_step_rad, z_step_ft], float)
    Ak = A - B @ G - H @ C

    def f(_t, X):
        x, z = X[:n], X[n:]
        e = _clip(r - C @ x, limits)
        u = -G @ z
        return np.concatenate([A @ x + B @ u, Ak @ z - H @ e])

    t = np.arange(0.0, t_end + 0.5 * dt, dt)
    sol = solve_ivp(f, (0.0, t[-1]), np.zeros(2 * n), t_eval=t, method="RK45", rtol=1e-9, atol=1e-11, max_step=0.05)
    if not sol.success:
        raise RuntimeError(f"closed-loop integration failed: {sol.message}")
    X = sol.y.T
    x, z = X[:, :n], X[:, n:]
    y = x @ C.T
    return StepResult(
        t=sol.t,
        psi_rad=y[:, 0],
        z_ft=y[:, 1],
        sternplane_rad=x[:, n - 2],
        rudder_rad=x[:, n - 1],
        command_rad=-(z @ G.T),
        psi_step_rad=float(psi_step_rad),
        z_step_ft=float(z_step_ft),
    )


def discrete_step(
    schedule,
    speed_kt,
    psi_step_rad=np.radians(10.0),
    z_step_ft=30.0,
    limits=None,
    t_end=300.0,
    period_s=0.1,
    substeps=5,
    mbc=None,
) -> StepResult:
    """The discrete scheduled compensator on the continuous linear plant at ``speed_kt``.

    The plant is the scheduled augmented model ``(A(speed), B)``, integrated exactly
    (ZOH transition) in ``substeps`` steps per period with the command held; the
    compensator (:class:`sub_autopilot.mbc.DiscreteMBC`) is updated once per
    period with the clipped sampled errors and the actual deflections (lag outputs).
    """
    from ..mbc import DiscreteMBC  # noqa: PLC0415

    A, _G, _H = schedule.at(speed_kt)
    B, C = schedule.B, schedule.C
    n = A.shape[0]
    mbc = mbc or DiscreteMBC(schedule, period_s=period_s)
    mbc.reset()
    h = period_s / substeps
    M = expm(np.block([[A, B], [np.zeros((2, n + 2))]]) * h)
    phi, gam = M[:n, :n], M[:n, n:]
    r = np.array([psi_step_rad, z_step_ft], float)
    steps = int(round(t_end / period_s))
    x = np.zeros(n)
    ts, ys, ds, us = [0.0], [C @ x], [x[n - 2 :].copy()], []
    u = np.zeros(2)
    for k in range(steps):
        e = _clip(r - C @ x, limits)
        u = mbc.update(e[0], e[1], x[n - 2 :], speed_kt)
        for j in range(substeps):
            x = phi @ x + gam @ u
            ts.append((k * substeps + j + 1) * h)
            ys.append(C @ x)
            ds.append(x[n - 2 :].copy())
            us.append(u.copy())
    us.append(u.copy())
    ys = np.array(ys)
    ds = np.array(ds)
    return StepResult(
        t=np.array(ts),
        psi_rad=ys[:, 0],
        z_ft=ys[:, 1],
        sternplane_rad=ds[:, 0],
        rudder_rad=ds[:, 1],
        command_rad=np.array(us),
        psi_step_rad=float(psi_step_rad),
        z_step_ft=float(z_step_ft),
    )


def step_metrics(res: StepResult) -> dict:
    """Thesis step-response figures (section 4.7.4) of a :class:`StepResult`.

    Returns
    -------
    dict
        ``heading_settle_s``, ``depth_settle_s`` (reach and stay within 10%),
        ``max_sternplane_deg`` / ``t_max_sternplane_s``, ``max_rudder_deg`` / ``t_max_rudder_s``
        (largest absolute lag output), ``heading_error_pct_end``, ``depth_error_pct_end``.
    """
    ks = int(np.argmax(np.abs(res.sternplane_rad)))
    kr = int(np.argmax(np.abs(res.rudder_rad)))
    return {
        "heading_settle_s": settling_time(res.t, res.psi_rad, res.psi_step_rad),
        "depth_settle_s": settling_time(res.t, res.z_ft, res.z_step_ft),
        "max_sternplane_deg": float(np.degrees(abs(res.sternplane_rad[ks]))),
        "t_max_sternplane_s": float(res.t[ks]),
        "max_rudder_deg": float(np.degrees(abs(res.rudder_rad[kr]))),
        "t_max_rudder_s": float(res.t[kr]),
        "heading_error_pct_end": float(100.0 * abs(res.psi_rad[-1] - res.psi_step_rad) / abs(res.psi_step_rad)),
        "depth_error_pct_end": float(100.0 * abs(res.z_ft[-1] - res.z_step_ft) / abs(res.z_step_ft)),
    }


def ramp(total, duration_s):
    """Reference offset ``t -> total * min(t / duration_s, 1)`` (the thesis's ramps: 30 deg or 50 ft over 100 s)."""
    total = float(total)
    duration_s = float(duration_s)
    if not (duration_s > 0.0 and np.isfinite(duration_s)):
        raise ValueError(f"ramp duration must be positive, got {duration_s!r} s")
    return lambda t: total * min(max(t, 0.0) / duration_s, 1.0)


def nonlinear_step(
    plant,
    schedule,
    speed_kt,
    psi_step_rad=np.radians(10.0),
    z_step_ft=30.0,
    t_end=300.0,
    period_s=0.1,
    substeps=2,
    actuator=None,
    limits="thesis",
    schedule_on="measured",
) -> StepResult:
    """The discrete scheduled compensator on a (nonlinear) plant, for design verification.

    Parameters
    ----------
    plant : sub_sim.plant.NonlinearPlant or LinearPlant
        Anything with ``trim(speed_kt)`` and ``derivatives(t, x, delta)`` (12+ states, thesis units).
    schedule : GainSchedule
    speed_kt : float
        Trim speed, kt.
    psi_step_rad, z_step_ft : float or callable
        Heading (rad) and depth (ft) orders relative to the trim (the thesis: 10 deg, 30 ft), or
        functions of time ``t -> offset`` (e.g. :func:`ramp`).  The result's ``psi_step_rad`` /
        ``z_step_ft`` are the final values.
    t_end, period_s : float
        Duration and controller period, s.
    substeps : int
        Plant/actuator integration steps (RK4) per controller period.
    actuator : sub_autopilot.actuator.ActuatorModel, optional
        Default: 0.1 rad/s lag, 12 deg/s rate limit, +-40/20/40 deg travel.
    limits : "thesis", (psi_rad, z_ft) or None
        Error limits; "thesis" uses :func:`sub_autopilot.schedule.error_limits` at ``speed_kt``.
    schedule_on : "measured" or "trim"
        Schedule on the plant's forward speed u (converted to kt) or on the trim speed.

    Returns
    -------
    StepResult
        Deviations from the trim; deflections are the actual surfaces minus trim.
    """
    from sub_sim.integrate import rk4_step  # noqa: PLC0415
    from sub_sim.units import fps_to_kt, wrap_angle  # noqa: PLC0415
    from ..actuator import ActuatorModel  # noqa: PLC0415
    from ..mbc import DiscreteMBC  # noqa: PLC0415
    from ..schedule import error_limits  # noqa: PLC0415

    tr = plant.trim(speed_kt)
    x = tr.x.copy()
    trim_d = np.asarray(tr.delta, float)
    act = actuator or ActuatorModel()
    act.reset(trim_d)
    mbc = DiscreteMBC(schedule, period_s=period_s)
    mbc.reset()
    lim = error_limits(speed_kt) if isinstance(limits, str) else limits
    psi_fn = psi_step_rad if callable(psi_step_rad) else (lambda _t, v=float(psi_step_rad): v)
    z_fn = z_step_ft if callable(z_step_ft) else (lambda _t, v=float(z_step_ft): v)
    h = period_s / substeps
    ts, ys, ds, us = [0.0], [(0.0, 0.0)], [(0.0, 0.0)], []
    steps = int(round(t_end / period_s))
    actual = act.actual
    u = np.zeros(2)
    for k in range(steps):
        tk = k * period_s
        e = np.array([wrap_angle(tr.x[8] + psi_fn(tk) - x[8]), tr.x[9] + z_fn(tk) - x[9]])
        e = _clip(e, lim)
        s = fps_to_kt(x[0]) if schedule_on == "measured" else speed_kt
        dev = actual - trim_d
        u = mbc.update(e[0], e[1], (dev[0], dev[2]), s)
        cmd = trim_d + np.array([u[0], 0.0, u[1]])
        for j in range(substeps):
            t = (k * substeps + j) * h
            actual = act.step(cmd, h)
            x = rk4_step(plant.derivatives, t, x, actual, h)
        ts.append((k + 1) * period_s)
        ys.append((wrap_angle(x[8] - tr.x[8]), x[9] - tr.x[9]))
        ds.append(((actual - trim_d)[0], (actual - trim_d)[2]))
        us.append(u.copy())
    us.append(u.copy())
    ys = np.array(ys)
    ds = np.array(ds)
    return StepResult(
        t=np.array(ts),
        psi_rad=ys[:, 0],
        z_ft=ys[:, 1],
        sternplane_rad=ds[:, 0],
        rudder_rad=ds[:, 1],
        command_rad=np.array(us),
        psi_step_rad=float(psi_fn(t_end)),
        z_step_ft=float(z_fn(t_end)),
    )
