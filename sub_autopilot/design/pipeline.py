"""The design pipeline: thesis reproduction, schedules from any linear model, grid checks.

* :func:`thesis_designs` runs the thesis's recipe (mu = 0.01, theta = R = I,
  q = 100 / 300 / 100 at 20 / 10 / 5 kt) on the corrected thesis models.
* :func:`design_schedule` designs a record per speed from any callable
  ``model_at(speed_kt) -> LinearModel`` (e.g. the linearization of the
  project's nonlinear plant) and writes the records and a schedule file.
* :func:`grid_table` checks a schedule on a fine speed grid: closed-loop
  stability and the MIMO margins of the scheduled compensator.
* :func:`reproduce` gathers everything ``sub-design reproduce`` prints, with the
  thesis's figures (:data:`THESIS`) next to the computed ones.

Units: speeds kt, frequencies rad/s, margins dB / deg, times s, deflections deg.
"""

from __future__ import annotations

import math
import os

import numpy as np

from . import analysis as an
from . import closed_loop as cl
from .ltr import DEFAULT_Q_BY_SPEED, Design, design_ltr
from .records import save_record, save_schedule_file
from ..schedule import GainSchedule, error_limits

__all__ = [
    "THESIS",
    "THESIS_GAINS",
    "thesis_designs",
    "thesis_schedule",
    "attach_analysis",
    "design_schedule",
    "discrete_loop_radius",
    "integrator_for_speed",
    "INTEGRATOR_SCHEDULE",
    "grid_table",
    "scheduled_margins",
    "step_20kt",
    "discrete_vs_continuous",
    "reproduce",
    "q_for_speed",
    "Q_SCHEDULE",
    "nonlinear_table",
]

#: Figures the thesis reports (section numbers next to each).
THESIS = {
    "margins": {  # sections 4.6, 5.3, 5.4 (designs) and 5.5.1 (interpolated)
        20.0: {
            "additive_gm_db": [-4.73, 11.2],
            "additive_pm_deg": 41.5,
            "section": "4.6",
            "note": "41.5 deg is inconsistent with GM [-4.73, 11.2] dB, which implies 42.4 deg",
        },
        10.0: {"additive_gm_db": [-4.48, 9.75], "additive_pm_deg": 39.4, "section": "5.3"},
        5.0: {
            "additive_gm_db": [-4.0, 7.95],
            "additive_pm_deg": 34.9,
            "section": "5.4",
            "note": "-4 dB printed rounded",
        },
        7.0: {"additive_gm_db": [-4.26, 8.69], "additive_pm_deg": 36.9, "section": "5.5.1"},
        15.0: {"additive_gm_db": [-4.64, 10.64], "additive_pm_deg": 41.4, "section": "5.5.1"},
    },
    "multiplicative": {"gm_db": [float("-inf"), 6.0], "pm_deg": 60.0, "section": "4.6, 5.3, 5.4, 5.5.1"},
    "crossover_rad_s": {  # loop T (sections 4.6, 5.3, 5.4), plant and augmented plant (2.4.6, 4.4.3, 5.3, 5.4)
        20.0: {
            "loop": 0.065,
            "plant": [1.0, 0.13],
            "augmented": [0.48, 0.1],
            "kf": 0.1,
            "loop_dc_db_at_1e-4": 55.0,
            "section": "2.4.6, 4.4.3, 4.6",
        },
        10.0: {"loop": 0.052, "plant": [0.51, 0.063], "augmented": [0.295, 0.059], "section": "5.3"},
        5.0: {"loop": [0.036, 0.032], "plant": [0.26, 0.032], "augmented": [0.19, 0.032], "section": "5.4"},
    },
    "step_20kt": {
        "heading_settle_s": 28.0,
        "depth_settle_s": 54.0,
        "max_sternplane_deg": 16.2,
        "t_max_sternplane_s": 2.0,
        "max_rudder_deg": 4.5,
        "t_max_rudder_s": 7.0,
        "section": "4.7.4",
    },
}

#: Large legible gain entries of Tables C.4, D.3, E.3: (row, col) 1-based -> value.  Entries the
#: corrections file flags as OCR misreads carry the probable reading (``OCR-CORRECTIONS.md``);
#: ``unresolved`` lists entries that differ for reasons the corrected model cannot settle.
THESIS_GAINS = {
    20.0: {
        "table": "C.4",
        "G": {
            (1, 3): 45.1,
            (1, 5): -2970.0,
            (1, 6): 0.301,
            (1, 8): -2020.0,
            (1, 10): 10.0,
            (1, 11): 21.1,
            (2, 2): 0.222,
            (2, 5): 0.708,
            (2, 6): -37.7,
            (2, 8): 0.522,
            (2, 9): -10.0,
            (2, 12): 4.13,
        },
        "misread": {(1, 3): "printed 0.481E+02", (1, 8): "printed -.292E+04"},
        "unresolved": {},
    },
    10.0: {
        "table": "D.3",
        "G": {
            (1, 3): 140.0,
            (1, 5): -8310.0,
            (1, 6): -2.39,
            (1, 8): -3110.0,
            (1, 10): 17.3,
            (1, 11): 10.2,
            (2, 2): 0.399,
            (2, 5): -7.17,
            (2, 6): -99.0,
            (2, 8): -2.94,
            (2, 9): -17.3,
            (2, 12): 3.10,
        },
        "misread": {
            (1, 5): "printed -0.031E+04",
            (1, 8): "printed -0.311E+00",
            (1, 10): "printed 0.170E+02",
            (2, 9): "printed -0.170E+02",
        },
        "unresolved": {
            (1, 11): "printed 0.102E+02; computed 15.1 for every plausible model edit, "
            "probably 0.152E+02 (5 read as 0)",
            (2, 5): "rudder gain on q, ~19 % high in D.3 (OCR-CORRECTIONS.md: sin phi0)",
            (2, 8): "rudder gain on theta, ~19 % high in D.3 (OCR-CORRECTIONS.md: sin phi0)",
        },
    },
    5.0: {
        "table": "E.3",
        "G": {
            (1, 3): 166.0,
            (1, 5): -9200.0,
            (1, 6): -1.67,
            (1, 8): -1730.0,
            (1, 10): 10.0,
            (1, 11): 7.53,
            (2, 5): -5.01,
            (2, 6): -110.0,
            (2, 8): -1.04,
            (2, 9): -10.0,
            (2, 12): 1.42,
        },
        "misread": {},
        "unresolved": {},
    },
}


#: Recovery weight q against speed for designs between the thesis's points: (speed kt, q),
#: interpolated linearly, flat outside.  5 kt 100, 10 kt 300 and 20 kt 100 are the thesis's.
#: From 15 kt up the thesis's error limits are 10 deg / 10 ft instead of 5 deg / 4 ft, 2.5 times
#: the depth error within the same 12 deg/s rate limit: with q = 100 at 15 kt the sternplane
#: rate-saturates, reaches its 40 deg travel and the depth loop limit-cycles on the nonlinear
#: plant, with q = 50 it peaks at 22 deg and settles in 63 s (measured, docs/design.md).  The
#: thesis's own simulation had no rate limit.
Q_SCHEDULE = ((5.0, 100.0), (10.0, 300.0), (12.5, 200.0), (15.0, 50.0), (20.0, 100.0))


#: PI corner wi (rad/s) of the integral action against speed, interpolated linearly, flat outside.
#: Chosen as the largest corner that keeps every design within 1 dB and 5 deg of the thesis's
#: additive margins at 5, 10 and 20 kt (above 20 kt: of its 20 kt design), the issue-10 target:
#: wi = 0.01 at 20 kt costs 1.03 dB of upper gain margin, 0.0075 costs 0.76 dB; at 5 kt 0.0075
#: costs 1.2 dB, 0.005 costs 0.91 dB (measured, docs/design.md "Integral action").
INTEGRATOR_SCHEDULE = ((5.0, 0.005), (10.0, 0.0075))


def integrator_for_speed(speed_kt: float) -> float:
    """PI corner wi (rad/s) of a design at ``speed_kt``: :data:`INTEGRATOR_SCHEDULE` interpolated."""
    s = float(speed_kt)
    if not math.isfinite(s):
        raise ValueError(f"speed_kt must be finite, got {speed_kt!r}")
    return float(np.interp(s, [p[0] for p in INTEGRATOR_SCHEDULE], [p[1] for p in INTEGRATOR_SCHEDULE]))


def q_for_speed(speed_kt: float) -> float:
    """Recovery weight q for a design at ``speed_kt``: :data:`Q_SCHEDULE` interpolated, flat outside."""
    s = float(speed_kt)
    if not math.isfinite(s):
        raise ValueError(f"speed_kt must be finite, got {speed_kt!r}")
    return float(np.interp(s, [p[0] for p in Q_SCHEDULE], [p[1] for p in Q_SCHEDULE]))


def attach_analysis(design: Design) -> Design:
    """Store poles, zeros, ranks and crossovers in ``design.extra`` (for the record)."""
    summary = an.design_summary(design)
    design.extra = {
        k: summary[k] for k in ("poles", "zeros", "ranks", "closed_loop_poles", "compensator_poles", "crossover_rad_s")
    }
    return design


def thesis_designs(analysis: bool = True) -> dict:
    """The thesis's three designs from its corrected models, keyed by speed (kt)."""
    from sub_sim.thesis_models import thesis_model  # noqa: PLC0415

    out = {}
    for s in (5.0, 10.0, 20.0):
        d = design_ltr(thesis_model(s), mu=0.01, q=DEFAULT_Q_BY_SPEED[s])
        out[s] = attach_analysis(d) if analysis else d
    return out


def thesis_schedule() -> GainSchedule:
    """Schedule of the thesis's three designs (section 5.5)."""
    return GainSchedule(thesis_designs(analysis=False).values())


def design_schedule(
    model_at,
    speeds_kt,
    out_dir,
    prefix,
    mu=0.01,
    q=None,
    schedule_file=None,
    description="",
    lag_rad_s=0.1,
    integrator=None,
    feedforward_plant=None,
) -> list:
    """Design one record per speed from ``model_at(speed_kt)`` and write them.

    Parameters
    ----------
    model_at : callable
        ``model_at(speed_kt) -> LinearModel`` (10 states, B columns sternplane, fairwater, rudder).
    speeds_kt : sequence of float
        Design speeds, kt.
    out_dir : str
        Directory for the records ``<prefix>_<speed>kt.yaml``.
    prefix : str
        File-name prefix (``thesis``, ``plant``).
    mu : float
        Loop-shaping scalar.
    q : float, callable or None
        Recovery weight, or ``q(speed_kt)``; default :func:`q_for_speed`.
    schedule_file : str, optional
        Also write a schedule file listing the records.
    description : str
        Stored in the schedule file.
    integrator : float, callable or None
        PI corner of the integral action (rad/s), or ``integrator(speed_kt)``; None: none
        (the thesis's designs).
    feedforward_plant : plant or None
        Measure the turn feedforward table on this (nonlinear) plant
        (:func:`sub_autopilot.design.feedforward.steady_turn_table`); None: no feedforward.

    Returns
    -------
    list of str
        Paths of the records written.
    """
    qf = q if callable(q) else ((lambda _s: float(q)) if q is not None else q_for_speed)
    wf = integrator if callable(integrator) else (lambda _s: integrator)
    paths = []
    for s in speeds_kt:
        model = model_at(float(s))
        d = design_ltr(model, mu=mu, q=qf(float(s)), lag_rad_s=lag_rad_s, integrator_rad_s=wf(float(s)))
        d.speed_kt = float(s)
        if feedforward_plant is not None:
            from .feedforward import steady_turn_table  # noqa: PLC0415

            d.feedforward = steady_turn_table(feedforward_plant, float(s), model=model)
        attach_analysis(d)
        name = f"{prefix}_{_speed_tag(s)}kt.yaml"
        paths.append(save_record(d, os.path.join(out_dir, name)))
    if schedule_file:
        save_schedule_file(schedule_file, paths, description=description)
    return paths


def _speed_tag(s) -> str:
    """File-name tag of a speed: 5 -> "05", 12.5 -> "12p5", 7.25 -> "07p25"."""
    whole, _, frac = f"{float(s):g}".partition(".")
    return f"{int(whole):02d}" + (f"p{frac}" if frac else "")


def scheduled_margins(schedule: GainSchedule, speed_kt: float, plant=None) -> dict:
    """Margins of the scheduled compensator at ``speed_kt``.

    ``plant`` is the augmented ``(A, B, C)`` the loop is closed around; by default the
    scheduled (interpolated) ``A`` with the schedule's B and C, as the thesis did for 7 and 15 kt.
    """
    A, G, H = schedule.at(speed_kt)
    wi = schedule.integrator_rad_s(speed_kt)
    if plant is None:
        # The scheduled design model; with integral action its loop is that of the flown
        # compensator on the vehicle (ltr module docstring), so the 14-state model closes it.
        return _loop_margins(A, schedule.B, schedule.C, A, schedule.B, schedule.C, G, H)
    Ap, Bp, Cp = plant
    return _loop_margins(Ap, Bp, Cp, A, schedule.B, schedule.C, G, H, integrator_rad_s=wi)


def _loop_margins(Ap, Bp, Cp, A, B, C, G, H, integrator_rad_s=0.0) -> dict:
    """Margins and stability of the compensator (A, B, C, G, H) on the plant (Ap, Bp, Cp).

    With ``integrator_rad_s`` the compensator is ``K_LQG (1 + wi/s)``
    (:func:`sub_autopilot.design.ltr.integral_compensator`) and the plant the vehicle's 12 states.
    """
    import control as ct  # noqa: PLC0415
    from .ltr import compensator, integral_compensator  # noqa: PLC0415

    if integrator_rad_s:
        K = integral_compensator(A, B, C, G, H, integrator_rad_s)
    else:
        K = compensator(A, B, C, G, H)
    P = an.plant_ss(Ap, Bp, Cp)
    loop = ct.series(K, P)
    cl_sys = ct.feedback(loop, np.eye(2))
    poles = np.linalg.eigvals(cl_sys.A)
    out = {"stable": bool(np.max(poles.real) < 0.0), "max_real_pole": float(np.max(poles.real))}
    out.update(an.loop_margins(loop))
    out["loop_crossover_rad_s"] = an.crossovers(loop)
    return out


def discrete_loop_radius(schedule: GainSchedule, speed_kt: float, plant=None, period_s: float = 0.1, mbc=None) -> float:
    """Largest |eigenvalue| of the discrete closed loop at ``speed_kt`` (< 1: stable).

    The flown compensator -- :class:`sub_autopilot.mbc.DiscreteMBC`'s update matrix at that
    speed, with its error integrators -- on the ZOH discretization of ``plant`` (the augmented
    12-state ``(A, B, C)``; default the schedule's own design model at that speed, its vehicle
    and lag states).  State ``[x (12), z (n), xi (2)]``, regulation (``e = -C x``).
    """
    from scipy.linalg import expm  # noqa: PLC0415
    from ..mbc import DiscreteMBC  # noqa: PLC0415

    m = mbc if mbc is not None else DiscreteMBC(schedule, period_s=period_s)
    Ts = m.period_s
    n = schedule.n_states
    if plant is None:
        A, _, _ = schedule.at(speed_kt)
        keep = list(range(10)) + [n - 2, n - 1]
        Ap, Bp, Cp = A[np.ix_(keep, keep)], schedule.B[keep, :], schedule.C[:, keep]
    else:
        Ap, Bp, Cp = (np.asarray(v, float) for v in plant)
    npl = Ap.shape[0]
    M = expm(np.block([[Ap, Bp], [np.zeros((2, npl + 2))]]) * Ts)
    phi, gam = M[:npl, :npl], M[:npl, npl:]
    K = m.matrices_at(speed_kt)
    Kuz, Kue, Kzz, Kze = K[:2, :n], K[:2, n:], K[2:, :n], K[2:, n:]
    s_used, _ = schedule.clamp(speed_kt)
    wi = schedule.integrator_rad_s(s_used)
    N = npl + n + 2
    F = np.zeros((N, N))
    ix, iz, ii = slice(0, npl), slice(npl, npl + n), slice(npl + n, N)
    # u = Kuz z + Kue (e + xi), e = -Cp x
    Fu = np.zeros((2, N))
    Fu[:, ix] = -Kue @ Cp
    Fu[:, iz] = Kuz
    Fu[:, ii] = Kue if schedule.integral else 0.0
    F[ix, :] = gam @ Fu
    F[ix, ix] += phi
    F[iz, ix] = -Kze @ Cp
    F[iz, iz] = Kzz
    F[iz, ii] = Kze if schedule.integral else 0.0
    F[ii, ii] = np.eye(2)
    F[ii, ix] = -Ts * wi * Cp
    if not schedule.integral:  # no integrator states: drop them (they would sit at 1)
        keep = list(range(npl + n))
        F = F[np.ix_(keep, keep)]
    return float(np.max(np.abs(np.linalg.eigvals(F))))


def grid_table(schedule: GainSchedule, lo=5.0, hi=30.0, step=0.5, plant_at=None) -> list:
    """Stability and margins of the scheduled compensator every ``step`` kt from ``lo`` to ``hi``.

    ``plant_at(speed_kt) -> (A, B, C)`` gives the augmented plant at each speed (e.g. the
    linearized nonlinear plant); by default the scheduled model itself (interpolated, and the
    end design beyond the schedule).  Rows: ``speed_kt``, ``scheduled_kt``, ``clamped`` and the
    keys of :func:`scheduled_margins`.
    """
    rows = []
    for s in np.arange(lo, hi + 0.5 * step, step):
        s = float(round(s, 6))
        used, clamped = schedule.clamp(s)
        plant = plant_at(s) if plant_at is not None else None
        row = {"speed_kt": s, "scheduled_kt": used, "clamped": clamped}
        row.update(scheduled_margins(schedule, s, plant))
        rows.append(row)
    return rows


def step_20kt(design: Design) -> dict:
    """Section 4.7.4: continuous linear loop at 20 kt, 10 deg / 30 ft steps, 10 deg / 10 ft error limits."""
    res = cl.continuous_step(design.A, design.B, design.C, design.G, design.H, limits=error_limits(20.0), t_end=300.0)
    return cl.step_metrics(res)


def discrete_vs_continuous(schedule: GainSchedule, speed_kt: float, period_s=0.1, t_end=300.0) -> dict:
    """Largest difference between the discrete scheduled loop and the continuous loop, % of step.

    Both loops use the error limits at ``speed_kt`` and the 10 deg / 30 ft steps.
    """
    A, G, H = schedule.at(speed_kt)
    lim = error_limits(speed_kt)
    c = cl.continuous_step(A, schedule.B, schedule.C, G, H, limits=lim, t_end=t_end, dt=period_s)
    d = cl.discrete_step(schedule, speed_kt, limits=lim, t_end=t_end, period_s=period_s, substeps=1)
    n = min(len(c.t), len(d.t))
    if not np.allclose(c.t[:n], d.t[:n], atol=1e-9):
        raise RuntimeError("continuous and discrete time bases differ")
    return {
        "speed_kt": float(speed_kt),
        "period_s": float(period_s),
        "psi_max_diff_pct": float(100.0 * np.max(np.abs(c.psi_rad[:n] - d.psi_rad[:n])) / abs(c.psi_step_rad)),
        "z_max_diff_pct": float(100.0 * np.max(np.abs(c.z_ft[:n] - d.z_ft[:n])) / abs(c.z_step_ft)),
        "continuous": cl.step_metrics(c),
        "discrete": cl.step_metrics(d),
    }


def nonlinear_table(schedule, speeds_kt, plant=None, t_end=None, ramps=True, rate_limit_deg_s=12.0) -> list:
    """The thesis's test manoeuvres on the nonlinear plant at each speed (sections 4.7, 5.2, 5.5.1).

    Simultaneous 10 deg / 30 ft steps, and (``ramps``) a 30 deg turn and a 50 ft dive each
    ramped over 100 s, with the error limits of :func:`sub_autopilot.schedule.error_limits`.
    Uses :func:`sub_autopilot.design.closed_loop.nonlinear_step` with the default actuator
    (0.1 rad/s lag, +-40 deg travel) and a rate limit of ``rate_limit_deg_s`` (12 deg/s;
    ``inf`` for none, as in the thesis's simulations).  ``t_end`` defaults to 600 s below 10 kt,
    300 s above.

    Returns
    -------
    list of dict
        ``speed_kt``, ``t_end_s``, the keys of :func:`~sub_autopilot.design.closed_loop.step_metrics`
        for the step, ``depth_overshoot_ft``, ``heading_overshoot_deg``; with ramps also
        ``turn_max_depth_excursion_ft``, ``turn_heading_error_pct_end``,
        ``dive_max_heading_deviation_deg``, ``dive_depth_overshoot_ft``, ``dive_depth_error_pct_end``.
    """
    if plant is None:
        from sub_sim.plant import NonlinearPlant  # noqa: PLC0415

        plant = NonlinearPlant()
    from ..actuator import ActuatorModel  # noqa: PLC0415

    rate = float(np.radians(rate_limit_deg_s)) if np.isfinite(rate_limit_deg_s) else float("inf")

    def act():
        return ActuatorModel(rate_limit_rad_s=rate)

    rows = []
    for s in speeds_kt:
        te = t_end if t_end is not None else (600.0 if s < 10.0 else 300.0)
        r = cl.nonlinear_step(plant, schedule, float(s), t_end=te, actuator=act())
        row = {"speed_kt": float(s), "t_end_s": te}
        row.update(cl.step_metrics(r))
        row["depth_overshoot_ft"] = float(max(0.0, np.max(r.z_ft) - r.z_step_ft))
        row["heading_overshoot_deg"] = float(max(0.0, np.degrees(np.max(r.psi_rad) - r.psi_step_rad)))
        if ramps:
            turn = cl.nonlinear_step(
                plant,
                schedule,
                float(s),
                psi_step_rad=cl.ramp(np.radians(30.0), 100.0),
                z_step_ft=0.0,
                t_end=te,
                actuator=act(),
            )
            row["turn_max_depth_excursion_ft"] = float(np.max(np.abs(turn.z_ft)))
            row["turn_heading_error_pct_end"] = float(
                100.0 * abs(turn.psi_rad[-1] - turn.psi_step_rad) / turn.psi_step_rad
            )
            dive = cl.nonlinear_step(
                plant, schedule, float(s), psi_step_rad=0.0, z_step_ft=cl.ramp(50.0, 100.0), t_end=te, actuator=act()
            )
            row["dive_max_heading_deviation_deg"] = float(np.degrees(np.max(np.abs(dive.psi_rad))))
            row["dive_depth_overshoot_ft"] = float(max(0.0, np.max(dive.z_ft) - 50.0))
            row["dive_depth_error_pct_end"] = float(100.0 * abs(dive.z_ft[-1] - 50.0) / 50.0)
        rows.append(row)
    return rows


def _complex_pairs(z):
    return [[float(np.real(v)), float(np.imag(v))] for v in z]


def reproduce(grid: bool = True) -> dict:
    """Everything ``sub-design reproduce`` reports, thesis next to computed.

    Returns
    -------
    dict
        ``designs`` -> speed string -> {``G``, ``H``, ``margins``, ``poles``, ``zeros``,
        ``crossover_rad_s``, ``loop_dc_db_at_1e-4``, ``gain_check``}; ``interpolated`` -> "7.0", "15.0"
        margins; ``step_20kt``; ``discrete_vs_continuous``; ``grid`` (0.5 kt table); ``thesis``.
    """
    designs = thesis_designs()
    out = {"designs": {}, "thesis": _jsonable_thesis()}
    for s, d in designs.items():
        loop = an.loop_ss(d.A, d.B, d.C, d.G, d.H)
        dc = 20.0 * np.log10(an.singular_values(loop, [1e-4])[0])
        gains = []
        for (i, j), ref in THESIS_GAINS[s]["G"].items():
            got = float(d.G[i - 1, j - 1])
            gains.append(
                {
                    "entry": f"G({i},{j})",
                    "thesis": ref,
                    "computed": got,
                    "rel_err_pct": 100.0 * abs(got - ref) / abs(ref),
                    "note": THESIS_GAINS[s]["misread"].get((i, j), "") or THESIS_GAINS[s]["unresolved"].get((i, j), ""),
                }
            )
        out["designs"][f"{s:g}"] = {
            "G": d.G.tolist(),
            "H": d.H.tolist(),
            "margins": d.margins,
            "poles": d.extra["poles"],
            "zeros": d.extra["zeros"],
            "ranks": d.extra["ranks"],
            "crossover_rad_s": d.extra["crossover_rad_s"],
            "loop_dc_db_at_1e-4": dc.tolist(),
            "gain_check": gains,
            "table": THESIS_GAINS[s]["table"],
            "H_minus_0p1_Ct_max_abs": float(np.max(np.abs(d.H - 0.1 * d.C.T))),
        }
    sched = GainSchedule(designs.values())
    out["plant_designs"] = plant_design_margins()
    out["interpolated"] = {f"{s:g}": scheduled_margins(sched, s) for s in (7.0, 15.0)}
    out["step_20kt"] = step_20kt(designs[20.0])
    out["discrete_vs_continuous"] = discrete_vs_continuous(sched, 20.0)
    if grid:
        out["grid"] = grid_table(sched)
    return out


def _thesis_reference(speed_kt):
    """The thesis design a project design is compared with: its own speed (5, 10, 20 kt), the
    20 kt design above 20 kt, None between (the thesis interpolated there)."""
    s = float(speed_kt)
    if s in (5.0, 10.0, 20.0):
        return s
    return 20.0 if s > 20.0 else None


def plant_design_margins(schedule=None, before=None) -> list:
    """Margins of the shipped plant designs next to the thesis's and the first release's.

    Rows per design speed: ``speed_kt``, ``integrator_rad_s``, ``margins`` (loop broken at the
    plant output), ``thesis_speed_kt`` and ``thesis`` (its margins, or None), ``before`` (the
    ``plant-noint`` design at that speed), ``floors_ok`` (additive PM >= 30 deg, multiplicative
    PM >= 45 deg), ``target_ok`` (within 1 dB and 5 deg of the thesis's; None where no thesis design).
    """
    from ..schedule import load_schedule  # noqa: PLC0415

    sch = schedule or load_schedule("plant")
    bef = before or load_schedule("plant-noint")
    old = {d.speed_kt: d.margins for d in bef.designs}
    rows = []
    for d in sch.designs:
        m = d.margins
        ts = _thesis_reference(d.speed_kt)
        t = THESIS["margins"].get(ts) if ts is not None else None
        target = None
        if t is not None:
            lo, hi = t["additive_gm_db"]
            target = bool(
                m["additive_gm_db"][1] >= hi - 1.0
                and m["additive_gm_db"][0] <= lo + 1.0
                and m["additive_pm_deg"] >= t["additive_pm_deg"] - 5.0
            )
        rows.append(
            {
                "speed_kt": d.speed_kt,
                "integrator_rad_s": d.integrator_rad_s,
                "margins": m,
                "thesis_speed_kt": ts,
                "thesis": t,
                "before": old.get(d.speed_kt),
                "floors_ok": bool(m["additive_pm_deg"] >= 30.0 and m["multiplicative_pm_deg"] >= 45.0),
                "target_ok": target,
            }
        )
    return rows


def trade_off(
    corners=(0.0, 0.005, 0.0075, 0.01, 0.02), speed_kt=30.0, feedforward=(True, False), scenario="turn_90"
) -> list:
    """Margin against the large turn's depth excursion, one design at ``speed_kt`` per corner.

    For each PI corner ``wi`` (0: no integral action) the plant design at ``speed_kt`` (q of
    :func:`q_for_speed`) with its turn feedforward table is flown through the batch core in the
    shaped order mode on ``scenario``, with and without the feedforward.  Rows: ``integrator_rad_s``,
    ``feedforward``, additive GM/PM, multiplicative PM, ``depth_excursion_ft``,
    ``heading_overshoot_deg``, ``turn_rate_deg_s`` (mean over 10-90 %).
    """
    from sub_sim.linearize import linearize  # noqa: PLC0415
    from sub_sim.plant import NonlinearPlant  # noqa: PLC0415
    from ..sil import batch  # noqa: PLC0415
    from .feedforward import steady_turn_table  # noqa: PLC0415

    plant = NonlinearPlant()
    model = linearize(plant, speed_kt)
    table = steady_turn_table(plant, speed_kt, model=model)
    rows = []
    for wi in corners:
        d = design_ltr(model, q=q_for_speed(speed_kt), integrator_rad_s=wi or None)
        d.feedforward = table if wi else {}
        sch = GainSchedule([d])
        for ff in feedforward if wi else (False,):
            r = batch.run(scenario, speed_kt=speed_kt, schedule=sch, autopilot_options={"feedforward": ff})
            z = r.depth / 0.3048
            h = np.degrees(r.heading)
            target = np.degrees(r.orders[0].value) if r.orders[0].kind == "heading" else np.degrees(r.orders[1].value)
            prog = h - h[0]
            ch = target - h[0]
            i10, i90 = np.argmax(prog >= 0.1 * ch), np.argmax(prog >= 0.9 * ch)
            rows.append(
                {
                    "integrator_rad_s": float(wi),
                    "feedforward": bool(ff),
                    "additive_gm_db": d.margins["additive_gm_db"],
                    "additive_pm_deg": d.margins["additive_pm_deg"],
                    "multiplicative_pm_deg": d.margins["multiplicative_pm_deg"],
                    "depth_excursion_ft": float(np.max(np.abs(z - z[0]))),
                    "heading_overshoot_deg": float(np.max(prog) - ch),
                    "turn_rate_deg_s": float(0.8 * ch / (r.t[i90] - r.t[i10])) if i90 > i10 else None,
                }
            )
    return rows


def _jsonable_thesis():
    def conv(x):
        if isinstance(x, dict):
            return {(f"{k:g}" if isinstance(k, float) else str(k)): conv(v) for k, v in x.items()}
        if isinstance(x, list):
            return [conv(v) for v in x]
        return x

    return conv(THESIS)
