"""Turn feedforward: the steady-turn rudder and the sternplane that cancels the turn's sink.

Beyond the thesis.  In a steady turn the boat rolls and its hull and sail make a
pitching moment and a heave force that drive it deeper (at 30 kt a 0.7 deg/s
turn sinks the project's vehicle at about 5 ft/s with the surfaces fixed).  To
the depth loop this is a disturbance that grows with the turn rate; a linear
compensator with crossover near 0.06 rad/s lets the boat leave its depth by tens
of feet before it answers.  The classic remedy of submarine depth keeping is a
feedforward of the sternplane from the turn rate, and, to follow a shaped heading
reference without lag, of the rudder the turn needs.

:func:`steady_turn_table` measures both on the nonlinear plant, per design
speed: for each rudder deflection in :data:`RUDDERS_DEG` it flies the plant
from straight trim with the surfaces fixed for ``t_s`` seconds, takes the steady
yaw rate ``r`` and sink rate ``zdot`` (a line through the last 60 s), and sets
the sternplane that cancels the sink with the linear model's steady-state depth
rate per sternplane ``k_z``: ``delta_s = -zdot / k_z``; one correction pass flies
the turn again with that sternplane.  The table is symmetric: a turn to the
other side uses the same sternplane and the opposite rudder.

At run time (:meth:`sub_autopilot.schedule.GainSchedule.feedforward`) the
reference's turn rate ``r_ref`` is looked up (linear in ``|r_ref|``, held beyond
the table), the tables of the two designs around the speed are interpolated
like the gains, and the deflection is turned into the lag input that produces
it, ``u_ff = delta_ff + delta_ff' / a`` (``a`` the 0.1 rad/s lag).  The
compensator is a two-degree-of-freedom one: its estimator sees the deflections
minus the feedforward's own lag output (:class:`sub_autopilot.mbc.DiscreteMBC`),
so the feedback works on what the feedforward did not do.

Units: rad, rad/s, ft/s, s.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["RUDDERS_DEG", "steady_turn_table", "depth_rate_per_sternplane", "check_table"]

#: Rudder deflections of the table, deg (positive: the plant turns to port, r < 0).
RUDDERS_DEG = (0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0)


def depth_rate_per_sternplane(model) -> float:
    """Steady depth rate per radian of sternplane of a 10-state linear model, ft/s/rad.

    The eight states other than psi and z settle (``A88 x = -B8 delta``); psi and z are
    free integrators of the model.
    """
    A = np.asarray(model.A, float)
    B = np.asarray(model.B, float)
    keep = list(range(8))
    x8 = -np.linalg.solve(A[np.ix_(keep, keep)], B[keep, 0])
    return float(A[9, keep] @ x8 + B[9, 0])


def _fly(plant, x0, delta, t_s, dt=0.5):
    from sub_sim.integrate import rk4_step  # noqa: PLC0415

    x = np.array(x0, dtype=float)
    f = plant.derivatives
    n = int(round(t_s / dt))
    ts, zs = [], []
    for k in range(n):
        x = rk4_step(f, k * dt, x, delta, dt)
        ts.append((k + 1) * dt)
        zs.append(x[9])
    ts, zs = np.array(ts), np.array(zs)
    tail = ts >= ts[-1] - 60.0
    zdot = float(np.polyfit(ts[tail], zs[tail], 1)[0])
    return float(x[5]), zdot


def steady_turn_table(plant, speed_kt, model=None, rudders_deg=RUDDERS_DEG, t_s=300.0) -> dict:
    """Steady turns of ``plant`` at ``speed_kt``: yaw rate, rudder and depth-holding sternplane.

    Parameters
    ----------
    plant : sub_sim.plant.NonlinearPlant
    speed_kt : float
    model : LinearModel, optional
        The linearization at ``speed_kt`` (for ``k_z``); computed when not given.
    rudders_deg : sequence of float
        Positive rudder deflections to fly, deg.
    t_s : float
        Length of each steady-turn run, s.

    Returns
    -------
    dict
        ``turn_rate_rad_s`` (ascending, from 0), ``rudder_rad`` (the deviation from trim that
        turns at that rate, so negative for a positive rate), ``sternplane_rad`` (deviation from
        trim that holds depth), ``depth_rate_per_sternplane_ft_s_rad``, ``source``.
    """
    from sub_sim.linearize import linearize  # noqa: PLC0415

    m = model if model is not None else linearize(plant, speed_kt)
    kz = depth_rate_per_sternplane(m)
    tr = plant.trim(speed_kt)
    rates, rudders, sterns = [0.0], [0.0], [0.0]
    for rd in sorted(float(v) for v in rudders_deg):
        d = np.array(tr.delta, dtype=float)
        d[2] += math.radians(rd)
        _r, zdot = _fly(plant, tr.x, d, t_s)
        ds = -zdot / kz
        d[0] += ds
        r, zdot2 = _fly(plant, tr.x, d, t_s)
        ds -= zdot2 / kz
        # Positive rudder turns the plant to port (r < 0): store by the positive turn rate.
        rates.append(-r)
        rudders.append(-math.radians(rd))
        sterns.append(ds)
    order = np.argsort(rates)
    table = {
        "turn_rate_rad_s": [float(rates[i]) for i in order],
        "rudder_rad": [float(rudders[i]) for i in order],
        "sternplane_rad": [float(sterns[i]) for i in order],
        "depth_rate_per_sternplane_ft_s_rad": kz,
        "source": f"steady turns of {plant!r} at {float(speed_kt):g} kt, surfaces fixed for {t_s:g} s "
        f"(sub_autopilot.design.feedforward.steady_turn_table)",
    }
    check_table(table, f"feedforward table at {speed_kt} kt")
    return table


def check_table(table, origin="feedforward table") -> dict:
    """Validate a feedforward table (as stored in a design record); returns it.

    Raises ValueError naming ``origin`` when a column is missing, the lengths differ, a value is
    non-finite, or the turn rates do not rise strictly from 0.
    """
    if not isinstance(table, dict):
        raise ValueError(f"{origin}: must be a mapping, got {type(table).__name__}")
    cols = ("turn_rate_rad_s", "rudder_rad", "sternplane_rad")
    missing = [c for c in cols if c not in table]
    if missing:
        raise ValueError(f"{origin}: lacks {missing}")
    try:
        arrs = [np.asarray(table[c], dtype=float).reshape(-1) for c in cols]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{origin}: columns must be lists of numbers ({exc})") from None
    if len({a.size for a in arrs}) != 1 or arrs[0].size < 2:
        raise ValueError(f"{origin}: {cols} must have the same length >= 2, got {[a.size for a in arrs]}")
    if not all(np.all(np.isfinite(a)) for a in arrs):
        raise ValueError(f"{origin}: non-finite entries")
    r = arrs[0]
    if r[0] != 0.0 or np.any(np.diff(r) <= 0.0):
        raise ValueError(f"{origin}: turn_rate_rad_s must start at 0 and rise strictly")
    return table
