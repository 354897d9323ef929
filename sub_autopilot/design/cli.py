"""``sub-design``: reproduce the thesis's designs, design schedules, draw the figures.

Commands::

    sub-design reproduce [--json] [--no-grid]
    sub-design schedule --from thesis|plant|model [--model FILE ...] [--speeds 5 10 20]
                        [--q Q] [--mu MU] [--out DIR] [--prefix NAME] [--schedule-file FILE]
    sub-design plots --out DIR [--no-schedule]
    sub-design grid [--records FILE ...] [--step 0.5] [--against scheduled|plant] [--json]
    sub-design verify [--records FILE ...] [--speeds ...] [--json]   (nonlinear plant)

No ROS import.  Units: kt, rad/s, dB, deg, s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

__all__ = ["main", "load_model_file"]


def _fmt(x, nd=3):
    if x is None:
        return "-"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_fmt(v, nd) for v in x) + "]"
    x = float(x)
    if math.isinf(x):
        return "-inf" if x < 0 else "inf"
    return f"{x:.{nd}g}" if abs(x) >= 1e4 or (abs(x) < 1e-3 and x != 0) else f"{x:.{nd}f}"


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    raise TypeError(f"not JSON serializable: {type(o)}")


def _sanitize(x):
    """Infinite floats -> strings "inf"/"-inf" so that the output is strict JSON."""
    if isinstance(x, dict):
        return {k: _sanitize(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_sanitize(v) for v in x]
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if isinstance(x, (np.floating,)):
        return _sanitize(float(x))
    return x


def load_model_file(path):
    """A :class:`sub_sim.linear_model.LinearModel` from YAML/JSON in the ``LinearModel.to_dict`` layout."""
    import yaml  # noqa: PLC0415
    from sub_sim.linear_model import LinearModel  # noqa: PLC0415

    with open(path, "r", encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    if isinstance(data, dict) and "model" in data and isinstance(data["model"], dict):
        data = data["model"]
    missing = [k for k in ("speed_kt", "A", "B") if not isinstance(data, dict) or k not in data]
    if missing:
        raise ValueError(f"{path}: a linear model file needs {missing}")
    kw = {k: data[k] for k in ("speed_kt", "A", "B", "x0", "u0", "C", "source") if k in data}
    kw.setdefault("x0", np.zeros(10))
    kw.setdefault("source", os.path.abspath(path))
    return LinearModel(**kw)


def _print_reproduce(rep, out=None):
    out = out or sys.stdout
    th = rep["thesis"]
    w = out.write
    w("LQG/LTR reproduction of Milliken (1984) from the corrected thesis models\n")
    w("(mu = 0.01, theta = R = I, q = 100 / 300 / 100 at 20 / 10 / 5 kt; psi in rad, z in ft)\n\n")
    w("MIMO margins                      thesis                      computed\n")
    for s in ("20", "10", "5"):
        m = rep["designs"][s]["margins"]
        t = th["margins"][s]
        w(
            f"  {s:>2} kt additive GM dB (sec {t['section']:>5})  {_fmt(t['additive_gm_db'], 3):<20} "
            f"{_fmt(m['additive_gm_db'], 3)}\n"
        )
        w(
            f"        additive PM deg            {_fmt(t['additive_pm_deg'], 3):<20} {_fmt(m['additive_pm_deg'], 3)}"
            f"{'   (' + t['note'] + ')' if 'note' in t else ''}\n"
        )
        w(
            f"        multiplicative GM / PM     [-inf, 6.000] / 60.0     "
            f"{_fmt(m['multiplicative_gm_db'], 3)} / {_fmt(m['multiplicative_pm_deg'], 3)}\n"
        )
    w(
        "\nThe shipped plant designs (config/designs/default_schedule.yaml: integral action, PI corner wi),\n"
        "loop broken at the plant output, next to the thesis's design (its speed; above 20 kt its 20 kt\n"
        "design) and the first release's designs without integral action (plant-noint)\n"
    )
    w(
        "  speed  wi rad/s  additive GM dB / PM deg        mult. PM   thesis GM / PM              "
        "before (no integral)         floors target\n"
    )
    for r in rep["plant_designs"]:
        m, t, b = r["margins"], r["thesis"], r["before"]
        tt = f"{_fmt(t['additive_gm_db'], 3)} / {t['additive_pm_deg']:.1f}" if t else "-"
        be = f"{_fmt(b['additive_gm_db'], 3)} / {b['additive_pm_deg']:.1f}" if b else "-"
        tgt = "-" if r["target_ok"] is None else ("ok" if r["target_ok"] else "MISSED")
        w(
            f"  {r['speed_kt']:>5g}  {r['integrator_rad_s']:<8g}  {_fmt(m['additive_gm_db'], 3):<18} / "
            f"{m['additive_pm_deg']:5.1f}   {m['multiplicative_pm_deg']:5.1f}    {tt:<27} {be:<28} "
            f"{'ok' if r['floors_ok'] else 'MISSED':<6} {tgt}\n"
        )
    for s in ("7", "15"):
        m = rep["interpolated"][s]
        t = th["margins"][s]
        w(f"  {s:>2} kt scheduled GM dB (5.5.1)    {_fmt(t['additive_gm_db'], 3):<20} {_fmt(m['additive_gm_db'], 3)}\n")
        w(f"        scheduled PM deg           {_fmt(t['additive_pm_deg'], 3):<20} {_fmt(m['additive_pm_deg'], 3)}\n")
    w("\nCrossovers, rad/s                 thesis                      computed (largest sv first)\n")
    for s in ("20", "10", "5"):
        c = rep["designs"][s]["crossover_rad_s"]
        t = th["crossover_rad_s"][s]
        for key in ("plant", "augmented", "loop"):
            w(f"  {s:>2} kt {key:<26} {_fmt(t.get(key), 3):<20} {_fmt(c[key], 3)}\n")
    w(
        f"  20 kt loop DC gain at 1e-4 rad/s  55 dB                  "
        f"{_fmt(rep['designs']['20']['loop_dc_db_at_1e-4'], 3)} dB\n"
    )
    w("\nControl gains G (large legible entries; misreads as OCR-CORRECTIONS.md reads them)\n")
    for s in ("20", "10", "5"):
        d = rep["designs"][s]
        w(f"  {s:>2} kt Table {d['table']}\n")
        for g in d["gain_check"]:
            note = f"  ({g['note']})" if g["note"] else ""
            w(
                f"      {g['entry']:<8} thesis {_fmt(g['thesis'], 4):>10}  computed {_fmt(g['computed'], 4):>10}  "
                f"{g['rel_err_pct']:5.2f} %{note}\n"
            )
        w(f"      max |H - 0.1 C'| = {d['H_minus_0p1_Ct_max_abs']:.2e}\n")
    from sub_sim import thesis_tables as T  # noqa: PLC0415

    thesis_pz = {
        "20": (list(T.POLES20) + [-0.1, -0.1], T.ZEROS20, "2.2 / 2.3 (+ lag poles)"),
        "10": (T.POLES10, T.ZEROS10, "D.2"),
        "5": (T.POLES5, T.ZEROS5, "E.2"),
    }
    w("\nPoles and transmission zeros (augmented plant), rad/s\n")
    for s in ("20", "10", "5"):
        d = rep["designs"][s]
        tp, tz, table = thesis_pz[s]
        w(f"  {s:>2} kt zeros  thesis (Table {table}): " + ", ".join(_cpx([c.real, c.imag]) for c in _srt(tz)) + "\n")
        w("        zeros  computed: " + ", ".join(_cpx(z) for z in d["zeros"]) + "\n")
        w("        poles  thesis:   " + ", ".join(_cpx([c.real, c.imag]) for c in _srt(tp)) + "\n")
        w("        poles  computed: " + ", ".join(_cpx(p) for p in d["poles"]) + "\n")
    st = rep["step_20kt"]
    ts = th["step_20kt"]
    w("\n20 kt linear step, 10 deg / 30 ft, error limits 10 deg / 10 ft (section 4.7.4)\n")
    for key, label in (
        ("heading_settle_s", "heading settle (10 %), s"),
        ("depth_settle_s", "depth settle (10 %), s"),
        ("max_sternplane_deg", "max sternplane, deg"),
        ("t_max_sternplane_s", "  at t, s"),
        ("max_rudder_deg", "max rudder, deg"),
        ("t_max_rudder_s", "  at t, s"),
    ):
        w(f"  {label:<30} {ts[key]:>8.1f}   {st[key]:>8.2f}\n")
    dv = rep["discrete_vs_continuous"]
    w(
        f"\nDiscrete (ZOH, Ts = {dv['period_s']} s) vs continuous at 20 kt: max difference psi "
        f"{dv['psi_max_diff_pct']:.3f} %, z {dv['z_max_diff_pct']:.3f} % of the step\n"
    )
    if "grid" in rep:
        _print_grid(rep["grid"], out, "Scheduled compensator on the scheduled model every 0.5 kt")


def _print_grid(rows, out, title):
    w = out.write
    w(f"\n{title}\n")
    w("  speed  used   stable  max Re(pole)  add GM dB          add PM   mult GM dB       mult PM  loop xover\n")
    for r in rows:
        w(
            f"  {r['speed_kt']:5.1f}  {r['scheduled_kt']:5.1f}  {str(r['stable']):<6}  {r['max_real_pole']:+.2e}"
            f"  {_fmt(r['additive_gm_db'], 3):<18} {r['additive_pm_deg']:6.2f}   "
            f"{_fmt(r['multiplicative_gm_db'], 3):<16} {r['multiplicative_pm_deg']:6.2f}  "
            f"{_fmt(r['loop_crossover_rad_s'], 3)}\n"
        )


def _srt(values):
    z = np.asarray(values, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


def _cpx(p):
    re, im = p
    return f"{re:+.5f}" if abs(im) < 1e-12 else f"{re:+.5f}{im:+.5f}j"


def _cmd_reproduce(args):
    from .pipeline import reproduce  # noqa: PLC0415

    rep = reproduce(grid=not args.no_grid)
    if args.json:
        json.dump(_sanitize(rep), sys.stdout, default=_json_default, indent=1)
        sys.stdout.write("\n")
    else:
        _print_reproduce(rep)
    return 0


def _cmd_schedule(args):
    from .pipeline import design_schedule, q_for_speed  # noqa: PLC0415
    from .records import config_dir  # noqa: PLC0415

    out = args.out or config_dir()
    if args.source == "thesis":
        from sub_sim.thesis_models import thesis_model  # noqa: PLC0415
        from .ltr import DEFAULT_Q_BY_SPEED  # noqa: PLC0415

        speeds = args.speeds or [5.0, 10.0, 20.0]
        bad = [s for s in speeds if s not in DEFAULT_Q_BY_SPEED]
        if bad:
            raise SystemExit(f"sub-design: the thesis has models at 5, 10 and 20 kt only, not {bad}")
        model_at = thesis_model
        q = args.q if args.q is not None else (lambda s: DEFAULT_Q_BY_SPEED[float(s)])
        prefix = args.prefix or "thesis"
        desc = "Milliken (1984) designs from the corrected thesis models"
    elif args.source == "plant":
        from sub_sim.linearize import linearize  # noqa: PLC0415
        from sub_sim.plant import NonlinearPlant  # noqa: PLC0415
        from .pipeline import integrator_for_speed  # noqa: PLC0415

        plant = NonlinearPlant()
        speeds = args.speeds or [5.0, 6.0, 7.0, 7.5, 8.0, 9.0, 10.0, 12.5, 15.0, 17.5, 20.0, 25.0, 30.0]
        model_at = lambda s: linearize(plant, s)  # noqa: E731
        q = args.q if args.q is not None else q_for_speed
        prefix = args.prefix or "plant"
        if args.no_integral:
            integrator, ff_plant = None, None
            desc = "LQG/LTR designs from linearizations of sub_sim.plant.NonlinearPlant, no integral action"
        else:
            integrator = args.integrator if args.integrator is not None else integrator_for_speed
            ff_plant = plant
            desc = (
                "LQG/LTR designs from linearizations of sub_sim.plant.NonlinearPlant, with integral action "
                "(PI corner per design, sub_autopilot.design.pipeline.INTEGRATOR_SCHEDULE) and the turn "
                "feedforward measured on the same plant"
            )
    else:
        if not args.model:
            raise SystemExit("sub-design schedule --from model needs --model FILE [FILE ...]")
        models = {}
        for p in args.model:
            m = load_model_file(p)
            models[float(m.speed_kt)] = m
        speeds = sorted(models)
        model_at = models.__getitem__
        q = args.q if args.q is not None else q_for_speed
        prefix = args.prefix or "model"
        desc = "LQG/LTR designs from " + ", ".join(args.model)
    if args.source != "plant":
        if args.integrator is not None and args.source == "thesis":
            raise SystemExit("sub-design: --integrator applies to --from plant or model designs")
        integrator = args.integrator
        ff_plant = None
    paths = design_schedule(
        model_at,
        speeds,
        out,
        prefix,
        mu=args.mu,
        q=q,
        schedule_file=args.schedule_file,
        description=desc,
        integrator=integrator,
        feedforward_plant=ff_plant,
    )
    for p in paths:
        print(p)
    if args.schedule_file:
        print(args.schedule_file)
    return 0


def _cmd_tradeoff(args):
    from .pipeline import trade_off  # noqa: PLC0415

    rows = trade_off(corners=args.corners, speed_kt=args.speed_kt, scenario=args.scenario)
    if args.json:
        print(json.dumps(_sanitize(rows), indent=1, default=_json_default))
        return 0
    print(
        f"Integral action: margin against the {args.scenario} depth excursion at {args.speed_kt:g} kt "
        "(one design, shaped orders, batch core)"
    )
    print("  wi rad/s  feedforward  additive GM dB        PM deg  mult. PM  depth exc. ft  hdg over deg  turn deg/s")
    for r in rows:
        print(
            f"  {r['integrator_rad_s']:<8g}  {'yes' if r['feedforward'] else 'no':<11}  "
            f"{_fmt(r['additive_gm_db'], 3):<20}  {r['additive_pm_deg']:6.1f}  {r['multiplicative_pm_deg']:8.1f}  "
            f"{r['depth_excursion_ft']:13.2f}  {r['heading_overshoot_deg']:12.2f}  {_fmt(r['turn_rate_deg_s'], 3)}"
        )
    return 0


def _cmd_plots(args):
    from .plots import write_all  # noqa: PLC0415

    for p in write_all(args.out, schedules=not args.no_schedule):
        print(p)
    return 0


def _cmd_grid(args):
    from ..schedule import GainSchedule  # noqa: PLC0415
    from .pipeline import grid_table  # noqa: PLC0415
    from .records import default_schedule_path  # noqa: PLC0415

    src = args.records or [default_schedule_path()]
    sched = GainSchedule.from_records(src[0] if len(src) == 1 and src[0].endswith("schedule.yaml") else src)
    plant_at = None
    if args.against == "plant":
        from sub_sim.linearize import linearize  # noqa: PLC0415
        from sub_sim.plant import NonlinearPlant  # noqa: PLC0415
        from .ltr import augment  # noqa: PLC0415

        plant = NonlinearPlant()
        plant_at = lambda s: augment(linearize(plant, s))  # noqa: E731
    rows = grid_table(sched, lo=args.lo, hi=args.hi, step=args.step, plant_at=plant_at)
    if args.json:
        json.dump(_sanitize(rows), sys.stdout, default=_json_default, indent=1)
        sys.stdout.write("\n")
    else:
        on = "the nonlinear plant linearized at each speed" if plant_at else "the scheduled model"
        _print_grid(rows, sys.stdout, f"Schedule {sched.speeds_kt} kt on {on}, every {args.step} kt")
    return 0


def _cmd_verify(args):
    from ..schedule import GainSchedule  # noqa: PLC0415
    from .pipeline import nonlinear_table  # noqa: PLC0415
    from .records import default_schedule_path  # noqa: PLC0415

    src = args.records or [default_schedule_path()]
    sched = GainSchedule.from_records(src[0] if len(src) == 1 and src[0].endswith("schedule.yaml") else src)
    rows = nonlinear_table(sched, args.speeds, ramps=not args.no_ramps, rate_limit_deg_s=args.rate_limit_deg_s)
    if args.json:
        json.dump(_sanitize(rows), sys.stdout, default=_json_default, indent=1)
        sys.stdout.write("\n")
        return 0
    print(
        f"Nonlinear plant, thesis error limits, 0.1 rad/s lag, {args.rate_limit_deg_s:g} deg/s rate limit, "
        f"+-40 deg travel; "
        f"schedule {sched.speeds_kt} kt"
    )
    print("Simultaneous 10 deg / 30 ft steps (settle = reach and stay within 10 %):")
    print("  speed  t_end  psi settle  z settle  max stern  max rudder  z overshoot  psi err end  z err end")
    for r in rows:
        print(
            f"  {r['speed_kt']:5.1f}  {r['t_end_s']:5.0f}  {r['heading_settle_s']:8.1f} s  {r['depth_settle_s']:6.1f} s"
            f"  {r['max_sternplane_deg']:5.1f} deg  {r['max_rudder_deg']:6.1f} deg  {r['depth_overshoot_ft']:8.2f} ft"
            f"  {r['heading_error_pct_end']:8.2f} %  {r['depth_error_pct_end']:7.2f} %"
        )
    if not args.no_ramps:
        print("30 deg turn and 50 ft dive, each ramped over 100 s:")
        print("  speed  turn: max depth excursion  psi err end   dive: max heading dev  z overshoot  z err end")
        for r in rows:
            print(
                f"  {r['speed_kt']:5.1f}  {r['turn_max_depth_excursion_ft']:20.2f} ft  {r['turn_heading_error_pct_end']:9.2f} %"
                f"  {r['dive_max_heading_deviation_deg']:18.3f} deg  {r['dive_depth_overshoot_ft']:8.2f} ft"
                f"  {r['dive_depth_error_pct_end']:7.2f} %"
            )
    return 0


def _parser():
    p = argparse.ArgumentParser(prog="sub-design", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reproduce", help="run the thesis recipe and print thesis vs computed")
    r.add_argument("--json", action="store_true", help="machine-readable output")
    r.add_argument("--no-grid", action="store_true", help="skip the 0.5 kt grid table")
    r.set_defaults(func=_cmd_reproduce)
    s = sub.add_parser("schedule", help="design a schedule and write the records")
    s.add_argument(
        "--from",
        dest="source",
        choices=("thesis", "plant", "model"),
        default="thesis",
        help="design models: thesis (the corrected thesis models, default), plant (linearized "
        "nonlinear plant) or model (the --model files)",
    )
    s.add_argument("--model", nargs="+", help="linear model files (LinearModel.to_dict layout, YAML/JSON)")
    s.add_argument("--speeds", nargs="+", type=float, help="design speeds, kt")
    s.add_argument("--q", type=float, default=None, help="recovery weight q (default: thesis values, interpolated)")
    s.add_argument("--mu", type=float, default=0.01, help="loop-shaping scalar mu (L = sqrt(mu) C')")
    s.add_argument("--out", help="output directory (default config/designs)")
    s.add_argument("--prefix", help="record file prefix")
    s.add_argument("--schedule-file", help="also write a schedule file listing the records")
    s.add_argument(
        "--integrator",
        type=float,
        default=None,
        help="PI corner wi of the integral action, rad/s (default for --from plant: the "
        "speed schedule of sub_autopilot.design.pipeline.INTEGRATOR_SCHEDULE)",
    )
    s.add_argument(
        "--no-integral",
        action="store_true",
        help="--from plant: no integral action and no feedforward (the wave-1 designs)",
    )
    s.set_defaults(func=_cmd_schedule)
    t = sub.add_parser("tradeoff", help="integral action: margins against a large turn's depth excursion")
    t.add_argument(
        "--corners",
        nargs="+",
        type=float,
        default=[0.0, 0.005, 0.0075, 0.01, 0.02],
        help="PI corners wi to design with, rad/s (0: no integral action)",
    )
    t.add_argument("--speed-kt", type=float, default=30.0, help="design and run speed, kt (default 30)")
    t.add_argument("--scenario", default="turn_90", help="scenario flown (default turn_90)")
    t.add_argument("--json", action="store_true", help="machine-readable output")
    t.set_defaults(func=_cmd_tradeoff)
    pl = sub.add_parser("plots", help="write the thesis figures as PNG")
    pl.add_argument("--out", required=True, help="output directory")
    pl.add_argument("--no-schedule", action="store_true", help="skip schedule_margins.png (a 0.5 kt grid)")
    pl.set_defaults(func=_cmd_plots)
    g = sub.add_parser("grid", help="stability and margins of a schedule on a fine speed grid")
    g.add_argument("--records", nargs="+", help="record files or one schedule file (default: default schedule)")
    g.add_argument("--lo", type=float, default=5.0, help="lowest speed of the grid, kt (default 5)")
    g.add_argument("--hi", type=float, default=30.0, help="highest speed of the grid, kt (default 30)")
    g.add_argument("--step", type=float, default=0.5, help="grid step, kt (default 0.5)")
    g.add_argument(
        "--against",
        choices=("scheduled", "plant"),
        default="scheduled",
        help="close the loop on the scheduled model or on the plant's linearization at each speed",
    )
    g.add_argument("--json", action="store_true", help="machine-readable output")
    g.set_defaults(func=_cmd_grid)
    v = sub.add_parser("verify", help="thesis step on the nonlinear plant at several speeds")
    v.add_argument("--records", nargs="+", help="record files or one schedule file (default: default schedule)")
    v.add_argument(
        "--speeds",
        nargs="+",
        type=float,
        default=[5, 7, 7.5, 10, 12.5, 15, 17.5, 20, 25, 30],
        help="speeds flown, kt (default 5 7 7.5 10 12.5 15 17.5 20 25 30)",
    )
    v.add_argument("--no-ramps", action="store_true", help="steps only")
    v.add_argument(
        "--rate-limit-deg-s",
        type=float,
        default=12.0,
        help="surface rate limit, deg/s (inf: none, as in the thesis's simulations)",
    )
    v.add_argument("--json", action="store_true", help="machine-readable output")
    v.set_defaults(func=_cmd_verify)
    return p


def main(argv=None) -> int:
    """Entry point of ``sub-design``."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:
        print(f"sub-design: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
