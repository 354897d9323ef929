"""``sub-sim``: check the simulated vehicle without ROS.

Subcommands::

    sub-sim trim --speed-kt S [--json]
    sub-sim linearize --speed-kt S [--json]
    sub-sim maneuver --speed-kt S [--rudder-deg D] [--sternplane-deg D] [--fairwater-deg D]
                     --duration T [--dt DT] [--every N] [--linear] [--vortex] [--json]
    sub-sim identify [--vortex] [--output PATH]
    sub-sim report [--vehicle PATH] [--vortex]

Units on the command line: knots, degrees, seconds; JSON carries thesis units (ft, ft/s, rad)
except the keys ending in ``_deg``.  ``--speed-kt`` for the thesis's labelled models (5, 10, 20)
with ``--linear``; the nonlinear plant trims at any speed in 5..30 kt.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

__all__ = ["main", "report", "maneuver"]

_STATE_KEYS = (
    ("u_fps", 1.0),
    ("v_fps", 1.0),
    ("w_fps", 1.0),
    ("p_rad_s", 1.0),
    ("q_rad_s", 1.0),
    ("r_rad_s", 1.0),
    ("phi_deg", math.degrees(1)),
    ("theta_deg", math.degrees(1)),
    ("psi_deg", math.degrees(1)),
    ("z_ft", 1.0),
    ("x_ft", 1.0),
    ("y_ft", 1.0),
)


def _plant(args):
    from .plant import LinearPlant, NonlinearPlant
    from .thesis_models import thesis_model

    if getattr(args, "linear", False):
        return LinearPlant(thesis_model(args.speed_kt))
    return NonlinearPlant(vehicle=getattr(args, "vehicle", None), vortex=getattr(args, "vortex", False))


def maneuver(
    plant, speed_kt, sternplane_deg=0.0, fairwater_deg=0.0, rudder_deg=0.0, duration_s=100.0, dt=None, every=1
):
    """Open-loop response from trim with the surfaces moved by the given amounts and held.

    Returns a dict of lists: ``t`` (s), the 12 common states (keys as in ``_STATE_KEYS``, psi
    and z relative to the trim start: psi_deg from 0, z_ft from 0) and the deflections (deg).
    """
    from .integrate import DEFAULT_DT_S, simulate

    dt = DEFAULT_DT_S if dt is None else dt
    tr = plant.trim(speed_kt)
    d = tr.delta + np.radians([sternplane_deg, fairwater_deg, rudder_deg])
    run = simulate(plant, tr.x, d, duration_s, dt)
    k = slice(None, None, max(1, int(every)))
    out = {
        "t": run.t[k].tolist(),
        "speed_kt": float(speed_kt),
        "plant": repr(plant),
        "trim_delta_deg": np.degrees(tr.delta).tolist(),
    }
    for i, (key, f) in enumerate(_STATE_KEYS):
        out[key] = (run.x[k, i] * f).tolist()
    for i, name in enumerate(("sternplane_deg", "fairwater_deg", "rudder_deg")):
        out[name] = np.degrees(run.delta[k, i]).tolist()
    out["units"] = {
        "t": "s",
        "u_fps": "ft/s",
        "z_ft": "ft (down)",
        "x_ft": "ft (north)",
        "y_ft": "ft (east)",
        "p_rad_s": "rad/s",
        "psi_deg": "deg",
    }
    return out


def _cmd_trim(args):
    from .plant import STATE_NAMES

    pl = _plant(args)
    tr = pl.trim(args.speed_kt)
    if args.json:
        print(
            json.dumps(
                {
                    "speed_kt": tr.speed_kt,
                    "states": list(STATE_NAMES),
                    "x": tr.x[:12].tolist(),
                    "delta_rad": tr.delta.tolist(),
                    "inputs": ["sternplane", "fairwater", "rudder"],
                    "residual": tr.residual,
                },
                indent=1,
            )
        )
    else:
        print(f"trim at {tr.speed_kt} kt (residual {tr.residual:.2e})")
        for n, v in zip(STATE_NAMES, tr.x):
            print(f"  {n:6s} {v: .6e}")
        print("  delta (sternplane, fairwater, rudder) deg:", np.round(np.degrees(tr.delta), 6).tolist())
    return 0


def _cmd_linearize(args):
    from .linearize import linearize, poles_zeros

    pl = _plant(args)
    if getattr(args, "linear", False):
        lm = pl.model
    else:
        lm = linearize(pl, args.speed_kt)
    if args.json:
        print(json.dumps(lm.to_dict(), indent=1))
    else:
        p, z = poles_zeros(lm)
        np.set_printoptions(precision=5, linewidth=160)
        print(lm.source)
        print("A =\n", lm.A, "\nB =\n", lm.B)
        print("poles:", np.sort_complex(p))
        print("zeros (sternplane, rudder -> psi, z):", np.sort_complex(z))
    return 0


def _cmd_maneuver(args):
    pl = _plant(args)
    out = maneuver(
        pl, args.speed_kt, args.sternplane_deg, args.fairwater_deg, args.rudder_deg, args.duration, args.dt, args.every
    )
    if args.json:
        print(json.dumps(out))
    else:
        t = out["t"]
        step = max(1, len(t) // 20)
        print(f"{'t s':>7} {'psi deg':>9} {'z ft':>9} {'u ft/s':>8} {'phi deg':>8} {'theta deg':>9}")
        for i in list(range(0, len(t), step)) + [len(t) - 1]:
            print(
                f"{t[i]:7.1f} {out['psi_deg'][i]:9.3f} {out['z_ft'][i]:9.3f} {out['u_fps'][i]:8.3f} "
                f"{out['phi_deg'][i]:8.3f} {out['theta_deg'][i]:9.3f}"
            )
    return 0


def _cmd_identify(args):
    from . import identify

    argv = (["--vortex"] if args.vortex else []) + (["--output", str(args.output)] if args.output else [])
    return identify.main(argv)


def report(vehicle=None, vortex=False, out=print):
    """Print the measured figures of issue 2 (poles/zeros, singular values, anchors, trim table).

    Returns a dict of the figures.
    """
    from .identify import (
        THESIS_POLES,
        THESIS_ZEROS,
        anchor_figures,
        anchor_runs,
        match_errors,
        sv_db,
        thesis_sv_refs,
        ANCHORS,
        SV_FREQS,
    )
    from .linearize import linearize, poles_zeros
    from .plant import NonlinearPlant
    from .thesis_models import THESIS_U0_FPS
    from .units import fps_to_kt

    pl = NonlinearPlant(vehicle=vehicle, vortex=vortex)
    fig = {"plant": repr(pl), "speeds": {}}
    refs = thesis_sv_refs()
    tables = {20.0: ("2.2", "2.3"), 10.0: ("D.2", "D.2"), 5.0: ("E.2", "E.2")}
    out(f"# sub-sim report: {pl!r}\n")
    out("## Linearization of the nonlinear plant vs the thesis (at the thesis trim speeds)")
    for s in (20.0, 10.0, 5.0):
        skt = fps_to_kt(THESIS_U0_FPS[s])
        lm = linearize(pl, skt)
        p, z = poles_zeros(lm)
        pp, ep = match_errors(p, THESIS_POLES[s])
        pz, ez = match_errors(z, THESIS_ZEROS[s])
        sv = sv_db(lm.A, lm.B[:, [0, 2]], lm.C)
        dsv = np.abs(sv - refs[s]).max(axis=0)
        tp, tz = tables[s]
        out(f"\n### {s:g} kt (u0 = {THESIS_U0_FPS[s]} ft/s = {skt:.3f} kt); poles Table {tp}, zeros Table {tz}")
        out(f"{'thesis pole':>26} {'plant pole':>26} {'error':>10}")
        nz = []
        for (r, c), e in sorted(zip(pp, ep), key=lambda a: (a[0][0].real, a[0][0].imag)):
            err = f"|p|={abs(c):.1e}" if abs(r) < 1e-6 else f"{100 * e:.2f}%"
            if abs(r) >= 1e-6:
                nz.append(e)
            out(f"{r.real:13.6f}{r.imag:+12.6f}j {c.real:13.6f}{c.imag:+12.6f}j {err:>10}")
        out(f"{'thesis zero':>26} {'plant zero':>26} {'error':>10}")
        for (r, c), e in sorted(zip(pz, ez), key=lambda a: (a[0][0].real, a[0][0].imag)):
            out(f"{r.real:13.6f}{r.imag:+12.6f}j {c.real:13.6f}{c.imag:+12.6f}j {100 * e:9.2f}%")
        integ = max(abs(c) for (r, c) in pp if abs(r) < 1e-6)
        out(
            f"max pole error {100 * max(nz):.2f}%, max zero error {100 * max(ez):.2f}%, free integrators "
            f"|p| <= {integ:.1e}; psi/z singular values vs corrected thesis model over "
            f"{SV_FREQS[0]:g}..{SV_FREQS[-1]:g} rad/s: max |dB| = {dsv[0]:.3f} (max SV), {dsv[1]:.3f} (min SV)"
        )
        fig["speeds"][s] = {
            "max_pole_err_pct": 100 * max(nz),
            "max_zero_err_pct": 100 * max(ez),
            "integrator_abs": integ,
            "sv_max_db": float(dsv.max()),
            "nmp_zero": float(max(z.real)),
        }
    out("\n## Open-loop anchors at 20 kt (thesis trim 33.33 ft/s), surfaces held 100 s (section 2.3.6)")
    a = anchor_figures(anchor_runs(pl))
    fig["anchors"] = a
    rows = [
        ("2 deg rudder: psi(100) deg", a["rudder_psi_deg"], ANCHORS["rudder_psi_deg"], a["lin_rudder_psi_deg"], -103.0),
        ("2 deg rudder: z(100) ft", a["rudder_z_ft"], ANCHORS["rudder_z_ft"], a["lin_rudder_z_ft"], -0.16),
        (
            "2 deg sternplane: z(100) ft",
            a["sternplane_z_ft"],
            ANCHORS["sternplane_z_ft"],
            a["lin_sternplane_z_ft"],
            633.0,
        ),
    ]
    out(f"{'':30s} {'plant':>9} {'thesis NL':>10} {'error':>7} {'our linear':>11} {'thesis lin':>11}")
    for name, v, t, lv, tl in rows:
        out(f"{name:30s} {v:9.2f} {t:10.2f} {100 * (v - t) / abs(t):6.1f}% {lv:11.2f} {tl:11.2f}")
    out(
        f"first 30 s, |nonlinear - corrected linear| max: rudder psi {a['d30_rudder_psi_deg']:.2f} deg, "
        f"rudder z {a['d30_rudder_z_ft']:.2f} ft, sternplane z {a['d30_sternplane_z_ft']:.2f} ft, "
        f"sternplane psi {a['d30_sternplane_psi_deg']:.4f} deg (thesis: within 1.5 deg and 1 ft)"
    )
    out("\n## Figure 2.2 check: initial q = r = 0.01 rad/s at 20 kt, no surface motion, 0..30 s")
    f22 = perturbation_check(pl)
    fig["figure_2_2"] = f22
    out("max |nonlinear - corrected linear| over 30 s: " + ", ".join(f"{k} {v:.3g}" for k, v in f22.items()))
    out(
        "\n## RK4 at the default step vs solve_ivp (DOP853, rtol=atol=1e-11): 300 s, 20 kt, "
        "2 deg sternplane + 10 deg rudder held"
    )
    acc = rk4_accuracy(pl)
    fig["rk4"] = acc
    out(
        f"dt = {acc['dt_s']} s: max |dpsi| = {acc['psi_err_deg']:.2e} deg, max |dz| = {acc['z_err_ft']:.2e} ft "
        "(target < 0.01 deg, 0.01 ft)"
    )
    out("\n## Trim, straight and level, 5..30 kt")
    out(
        f"{'kt':>3} {'u ft/s':>8} {'theta deg':>10} {'phi deg':>10} {'stern deg':>10} {'rudder deg':>10} {'residual':>9}"
    )
    fig["trim"] = {}
    for s in range(5, 31):
        tr = pl.trim(float(s))
        out(
            f"{s:3d} {tr.x[0]:8.3f} {math.degrees(tr.x[7]):10.2e} {math.degrees(tr.x[6]):10.2e} "
            f"{math.degrees(tr.delta[0]):10.2e} {math.degrees(tr.delta[2]):10.2e} {tr.residual:9.1e}"
        )
        fig["trim"][s] = tr.x[0]
    return fig


def perturbation_check(plant, duration_s=30.0):
    """Thesis Figure 2.2: q = r = 0.01 rad/s from the 20 kt trim, surfaces at trim; max differences."""
    from .integrate import simulate
    from .plant import LinearPlant
    from .thesis_models import THESIS_U0_FPS, thesis_model
    from .units import fps_to_kt

    lin = LinearPlant(thesis_model(20.0))
    tn, tl = plant.trim(fps_to_kt(THESIS_U0_FPS[20.0])), lin.trim(20.0)
    xn, xl = tn.x.copy(), tl.x.copy()
    xn[4] = xn[5] = xl[4] = xl[5] = 0.01
    rn = simulate(plant, xn, tn.delta, duration_s, 0.1).x
    rl = simulate(lin, xl, tl.delta, duration_s, 0.1).x
    d = np.abs(rn[:, :10] - rl[:, :10]).max(axis=0)
    return {
        "u_fps": d[0],
        "v_fps": d[1],
        "w_fps": d[2],
        "phi_deg": math.degrees(d[6]),
        "theta_deg": math.degrees(d[7]),
        "psi_deg": math.degrees(d[8]),
        "z_ft": d[9],
    }


def rk4_accuracy(plant, duration_s=300.0):
    """Largest psi (deg) and z (ft) difference of RK4 at the default step from solve_ivp."""
    from scipy.integrate import solve_ivp
    from .integrate import DEFAULT_DT_S, simulate

    tr = plant.trim(20.0)
    d = tr.delta + np.radians([2.0, 0.0, 10.0])
    ref = solve_ivp(
        lambda t, x: plant.derivatives(t, x, d),
        (0.0, duration_s),
        tr.x,
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        dense_output=True,
    )
    run = simulate(plant, tr.x, d, duration_s, DEFAULT_DT_S)
    xr = ref.sol(run.t).T
    return {
        "dt_s": DEFAULT_DT_S,
        "psi_err_deg": float(np.degrees(np.abs(run.x[:, 8] - xr[:, 8]).max())),
        "z_err_ft": float(np.abs(run.x[:, 9] - xr[:, 9]).max()),
    }


def _cmd_report(args):
    report(vehicle=args.vehicle, vortex=args.vortex)
    return 0


def build_parser():
    ap = argparse.ArgumentParser(prog="sub-sim", description="Simulated submarine (Milliken 1984) without ROS.")
    sub = ap.add_subparsers(dest="cmd", required=True)

    def common(p, speed=True):
        if speed:
            p.add_argument("--speed-kt", type=float, required=True, help="speed, kt (5..30)")
        p.add_argument("--vehicle", default=None, help="vehicle YAML (default config/vehicle/thesis_vehicle.yaml)")
        p.add_argument("--vortex", action="store_true", help="fairwater vortex memory on")
        p.add_argument("--linear", action="store_true", help="the thesis's corrected linear model (5, 10, 20 kt)")
        p.add_argument("--json", action="store_true", help="JSON output")

    p = sub.add_parser("trim", help="straight, level trim")
    common(p)
    p.set_defaults(func=_cmd_trim)
    p = sub.add_parser("linearize", help="A, B, C about trim (thesis order and units)")
    common(p)
    p.set_defaults(func=_cmd_linearize)
    p = sub.add_parser("maneuver", help="open-loop response from trim, surfaces held")
    common(p)
    p.add_argument(
        "--rudder-deg",
        type=float,
        default=0.0,
        help="rudder deflection held from t = 0, deg, change from trim (default 0)",
    )
    p.add_argument(
        "--sternplane-deg",
        type=float,
        default=0.0,
        help="sternplane deflection held from t = 0, deg, change from trim (default 0)",
    )
    p.add_argument(
        "--fairwater-deg",
        type=float,
        default=0.0,
        help="fairwater plane deflection held from t = 0, deg, change from trim (default 0)",
    )
    p.add_argument("--duration", type=float, required=True, help="simulated time, s")
    p.add_argument("--dt", type=float, default=None, help="RK4 step, s (default sub_sim.integrate.DEFAULT_DT_S)")
    p.add_argument("--every", type=int, default=1, help="output every N-th step")
    p.set_defaults(func=_cmd_maneuver)
    p = sub.add_parser("identify", help="regenerate config/vehicle/thesis_vehicle*.yaml")
    p.add_argument(
        "--vortex",
        action="store_true",
        help="calibrate with the fairwater vortex memory on (thesis_vehicle_vortex.yaml)",
    )
    p.add_argument(
        "--output",
        default=None,
        help="output YAML (default config/vehicle/thesis_vehicle.yaml, or _vortex with --vortex)",
    )
    p.set_defaults(func=_cmd_identify)
    p = sub.add_parser("report", help="measured figures of issue 2")
    p.add_argument("--vehicle", default=None, help="vehicle YAML (default config/vehicle/thesis_vehicle.yaml)")
    p.add_argument("--vortex", action="store_true", help="fairwater vortex memory on")
    p.set_defaults(func=_cmd_report)
    return ap


def main(argv=None):
    """Entry point of ``sub-sim``."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, KeyError, OSError) as exc:  # bad numbers, missing coefficients or files
        print(f"sub-sim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
