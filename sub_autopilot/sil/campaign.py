"""Monte Carlo campaigns: N perturbed vehicles x speeds of one scenario, on Dask, to Parquet.

``sub-sil campaign --vehicles N --scenario NAME [--speeds LIST] [--duration-s S] [--seed K]
[--scheduler ADDR] --out DIR [--json]``.

Inputs of run ``id`` (all in its Parquet row, so that any run can be flown again alone):
the speed, the scenario (and duration), and, drawn from ``numpy.random.default_rng([seed, id])``,
a factor ``1 + spread * X`` on every hydrodynamic coefficient of :data:`PERTURBED` (``X``
uniform on [-1, 1] or standard normal clipped to +-3, ``--distribution``), a current of
uniform direction and speed up to ``--current-kt``, and the seed of the sensor noise (the
scenario's noise levels, or ``--noise-heading-deg`` / ``--noise-depth-ft``).  Run ids are
``speed_index * N + vehicle``.

Work: per speed, the runs are cut into chunks of ``--chunk`` vehicles (default 1000); one chunk
is one vectorized :func:`sub_autopilot.sil.fleet.run_fleet` call (one Dask task).  numpy's
per-call cost is paid once per array operation for the whole chunk, so larger chunks are cheaper
per vehicle (bench/README.md: 1000 vehicles 11 % cheaper than 500); smaller ones lose less to an
interruption and spread over more workers.  Each finished chunk
is written at once as ``DIR/parts/<speed>-<first id>.parquet`` (temp file + rename), so an
interrupted campaign resumes without recomputing finished chunks; the campaign ends by writing
``DIR/runs.parquet`` (every row, sorted by run id) and the report (``DIR/report.md`` and plots):
pass probability per speed and per criterion, the margin to each limit, the worst runs.
Metrics and verdicts come from :mod:`sub_autopilot.analysis.metrics` and ``criteria``.

Scheduler: ``--scheduler tcp://host:port`` uses that Dask cluster; otherwise a LocalCluster of
``--workers`` processes (default 2); ``--workers 0`` runs in this process without Dask.
``--refly ID`` flies run ``ID`` of ``DIR/runs.parquet`` again through the scalar batch runner
and prints its figures next to the stored ones.  Progress goes to stderr; ``--json`` prints a
summary (including the scheduler used) on stdout.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["PERTURBED", "CampaignSpec", "run_inputs", "run_chunk", "run_campaign", "refly", "write_report", "main"]

#: Coefficients a campaign perturbs: the hydrodynamic ones (forces, moments, added masses, crossflow
#: drag); mass, inertia, geometry, propulsion and hydrostatics stay as identified.
PERTURBED = (
    "Xvv Xww Xvr Xwq Xqq Xrr Xdsds Xdrdr Xdbdb Xudot Yv Ydr Yp Yr Yvdot Ypdot Yrdot "
    "Zw Zds Zdb Zvv Zq Zvr Zrr Zwdot Zqdot Kv Kdr Kp Kr Kvdot Kpdot Krdot "
    "Mw Mds Mdb Mvv Mq Mvr Mrr Mwdot Mqdot Nv Ndr Np Nr Nvdot Npdot Nrdot Cdy Cdz"
).split()
DISTRIBUTIONS = ("uniform", "normal")
STATUS_RANK = {"skip": 0, "pass": 1, "warn": 2, "fail": 3}


@dataclass
class CampaignSpec:
    """What a campaign runs (JSON in ``DIR/campaign.json``; a resumed campaign must match it)."""

    scenario: str
    vehicles: int
    speeds_kt: list
    duration_s: float | None = None
    seed: int = 0
    spread: float = 0.2
    distribution: str = "uniform"
    current_kt: float = 0.0
    noise_heading_deg: float | None = None
    noise_depth_ft: float | None = None
    chunk: int = 1000
    criteria: str | None = None
    extra: dict = field(default_factory=dict)

    def validate(self):
        from ..errors import ConfigError  # noqa: PLC0415

        if self.vehicles < 1:
            raise ConfigError(f"--vehicles must be >= 1, got {self.vehicles}")
        if not self.speeds_kt or not all(5.0 <= float(s) <= 30.0 for s in self.speeds_kt):
            raise ConfigError(f"--speeds must be in [5, 30] kt, got {self.speeds_kt}")
        if self.distribution not in DISTRIBUTIONS:
            raise ConfigError(f"--distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}")
        if not (0.0 <= self.spread < 1.0):
            raise ConfigError(f"--spread must be in [0, 1), got {self.spread}")
        if not (0.0 <= self.current_kt <= 10.0):
            raise ConfigError(f"--current-kt must be in [0, 10], got {self.current_kt}")
        if self.chunk < 1:
            raise ConfigError(f"--chunk must be >= 1, got {self.chunk}")
        if self.duration_s is not None and not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise ConfigError(f"--duration-s must be > 0, got {self.duration_s}")
        return self


def _scenario(spec):
    import dataclasses  # noqa: PLC0415

    from sub_sim.units import rad  # noqa: PLC0415

    from .scenarios import load_scenario  # noqa: PLC0415

    sc = load_scenario(spec.scenario)
    ch = {}
    if spec.duration_s is not None:
        ch["duration_s"] = float(spec.duration_s)
    if spec.noise_heading_deg is not None:
        ch["noise_heading_rad"] = rad(float(spec.noise_heading_deg))
    if spec.noise_depth_ft is not None:
        ch["noise_depth_ft"] = float(spec.noise_depth_ft)
    return dataclasses.replace(sc, **ch) if ch else sc


def run_inputs(spec, run_id):
    """The inputs of run ``run_id``: dict with the speed, factors per coefficient, current, noise seed."""
    nv = spec.vehicles
    if not (0 <= run_id < nv * len(spec.speeds_kt)):
        raise ValueError(f"run id {run_id} outside 0..{nv * len(spec.speeds_kt) - 1}")
    rng = np.random.default_rng([int(spec.seed), int(run_id)])
    if spec.distribution == "uniform":
        x = rng.uniform(-1.0, 1.0, len(PERTURBED))
    else:
        x = np.clip(rng.standard_normal(len(PERTURBED)), -3.0, 3.0)
    factors = 1.0 + spec.spread * x
    ang = rng.uniform(0.0, 2.0 * math.pi)
    mag = spec.current_kt * rng.uniform(0.0, 1.0)
    noise_seed = int(rng.integers(0, 2**31 - 1))
    return {
        "run_id": int(run_id),
        "speed_kt": float(spec.speeds_kt[run_id // nv]),
        "factors": {k: float(f) for k, f in zip(PERTURBED, factors)},
        "current_north_kt": float(mag * math.cos(ang)),
        "current_east_kt": float(mag * math.sin(ang)),
        "noise_seed": noise_seed,
    }


def _vehicle(base, inp):
    return base.with_coefficients(**{k: base.c[k] * f for k, f in inp["factors"].items()})


def _criteria(spec):
    from ..analysis.criteria import criteria_path, load_criteria  # noqa: PLC0415

    return load_criteria(criteria_path(spec.criteria) if spec.criteria else None)


def _margin(crit, cr, value, speed_kt):
    """Distance to the limit (positive: inside), in the metric's unit; None when undecidable."""
    if value is None or speed_kt is None:
        return None
    v = float(value)
    if not math.isfinite(v):
        return -math.inf
    out = []
    for spec, kind in ((cr.max, "max"), (cr.min, "min"), (cr.max_abs, "max_abs")):
        if spec is None:
            continue
        lim = crit.limit(spec, speed_kt)
        out.append(lim - v if kind == "max" else (v - lim if kind == "min" else lim - abs(v)))
    return min(out) if out else None


HEADLINE = (
    "heading_settle_s",
    "depth_settle_s",
    "heading_overshoot_deg",
    "depth_overshoot_ft",
    "max_rudder_deg",
    "max_sternplane_deg",
    "max_pitch_deg",
)


def evaluate(run, crit):
    """Headline metrics, per-criterion worst status and margin, and the verdict of one Run."""
    from ..analysis.criteria import check  # noqa: PLC0415
    from ..analysis.metrics import run_metrics  # noqa: PLC0415

    m = run_metrics(run)
    row = {k: (None if m.get(k) is None else float(m[k])) for k in HEADLINE}
    by_id = {c.id: c for c in crit.criteria}
    worst = {}
    for r in check(m, crit):
        cr = by_id[r.id]
        mg = _margin(crit, cr, r.value, r.speed_kt)
        st, old_mg = worst.get(r.id, ("skip", None))
        if STATUS_RANK[r.status] > STATUS_RANK[st]:
            st = r.status
        if mg is not None and (old_mg is None or mg < old_mg):
            old_mg = mg
        worst[r.id] = (st, old_mg)
    for cid, (st, mg) in worst.items():
        row[f"{cid}__status"] = st
        row[f"{cid}__margin"] = math.nan if mg is None else float(mg)
    row["passed"] = all(st != "fail" for st, _ in worst.values())
    return row


def run_chunk(spec_dict, speed_kt, run_ids):
    """One vectorized chunk: the Parquet rows (list of dicts) of ``run_ids`` (all at ``speed_kt``)."""
    from sub_sim.units import kt_to_fps  # noqa: PLC0415
    from sub_sim.vehicle import load_vehicle  # noqa: PLC0415

    from .fleet import run_fleet  # noqa: PLC0415

    spec = CampaignSpec(**spec_dict)
    sc = _scenario(spec)
    base = load_vehicle()
    inps = [run_inputs(spec, i) for i in run_ids]
    vehicles = [_vehicle(base, p) for p in inps]
    cur = np.array([[kt_to_fps(p["current_north_kt"]), kt_to_fps(p["current_east_kt"])] for p in inps])
    seeds = [p["noise_seed"] for p in inps]
    t0 = time.perf_counter()
    fr = run_fleet(sc, vehicles, speed_kt=speed_kt, current_fps=cur, seeds=seeds)
    wall = time.perf_counter() - t0
    crit = _criteria(spec)
    rows = []
    for j, p in enumerate(inps):
        row = {
            "run_id": p["run_id"],
            "scenario": sc.name,
            "speed_kt": p["speed_kt"],
            "duration_s": float(sc.duration_s),
            "seed": int(spec.seed),
            "distribution": spec.distribution,
            "spread": float(spec.spread),
            "current_north_kt": p["current_north_kt"],
            "current_east_kt": p["current_east_kt"],
            "noise_heading_rad": float(sc.noise_heading_rad),
            "noise_depth_ft": float(sc.noise_depth_ft),
            "noise_seed": p["noise_seed"],
            "final_heading_deg": math.degrees(float(fr.heading_rad[-1, j])),
            "final_depth_ft": float(fr.depth_ft[-1, j]),
        }
        row.update({f"k_{k}": f for k, f in p["factors"].items()})
        row.update(evaluate(fr.run(j), crit))
        row["chunk_wall_s"] = wall
        rows.append(row)
    return rows


def _parts_dir(out):
    return Path(out) / "parts"


def _chunks(spec):
    nv = spec.vehicles
    out = []
    for si, s in enumerate(spec.speeds_kt):
        for a in range(0, nv, spec.chunk):
            ids = list(range(si * nv + a, si * nv + min(a + spec.chunk, nv)))
            out.append((f"{si:03d}-{ids[0]:08d}", float(s), ids))
    return out


def _write_rows(rows, path):
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    tmp = path.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pylist(rows), tmp)
    os.replace(tmp, path)


def _log(msg):
    print(f"[campaign] {msg}", file=sys.stderr, flush=True)


def run_campaign(spec, out, scheduler=None, workers=2, progress=True):
    """Run (or resume) a campaign into ``out``; returns the summary dict."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    from ..errors import ConfigError  # noqa: PLC0415

    spec.validate()
    wall0 = time.perf_counter()
    out = Path(out)
    parts = _parts_dir(out)
    parts.mkdir(parents=True, exist_ok=True)
    sj = out / "campaign.json"
    spec_dict = asdict(spec)
    if sj.exists():
        old = json.loads(sj.read_text())
        if old != spec_dict:
            raise ConfigError(f"{out}: holds a different campaign ({sj}); use a new --out directory")
    else:
        sj.write_text(json.dumps(spec_dict, indent=1))
    chunks = _chunks(spec)
    todo = [c for c in chunks if not (parts / f"{c[0]}.parquet").exists()]
    if progress:
        _log(f"{len(chunks)} chunks, {len(chunks) - len(todo)} already done, {len(todo)} to run")
    sched_used = "in-process"
    done = len(chunks) - len(todo)
    if todo and (scheduler or workers > 0):
        from dask.distributed import Client, LocalCluster, as_completed  # noqa: PLC0415

        if scheduler:
            client = Client(scheduler)
            cluster = None
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        sched_used = client.scheduler.address
        if progress:
            _log(f"scheduler {sched_used} ({'given' if scheduler else f'LocalCluster, {workers} workers'})")
        try:
            futs = {client.submit(run_chunk, spec_dict, s, ids, pure=False): name for name, s, ids in todo}
            for fut in as_completed(futs):
                name = futs[fut]
                _write_rows(fut.result(), parts / f"{name}.parquet")
                done += 1
                if progress:
                    _log(f"chunk {name} done ({done}/{len(chunks)})")
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        for name, s, ids in todo:
            _write_rows(run_chunk(spec_dict, s, ids), parts / f"{name}.parquet")
            done += 1
            if progress:
                _log(f"chunk {name} done ({done}/{len(chunks)})")
    tables = [pq.read_table(parts / f"{c[0]}.parquet") for c in chunks]
    table = pa.concat_tables(tables, promote_options="default").sort_by("run_id")
    pq.write_table(table, out / "runs.parquet")
    wall = time.perf_counter() - wall0
    n_runs = table.num_rows
    summary = write_report(table, out, spec)
    summary.update(
        {
            "out": str(out),
            "scheduler": sched_used,
            "runs": n_runs,
            "chunks": len(chunks),
            "chunks_resumed": len(chunks) - len(todo),
            "wall_s": wall,
            "simulated_s": n_runs * float(table.column("duration_s")[0].as_py()),
        }
    )
    summary["aggregate_x_real_time"] = summary["simulated_s"] / wall if wall > 0 else math.inf
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def write_report(table, out, spec):
    """``report.md`` and plots from the campaign's rows; returns the summary dict."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    rows = table.to_pylist()
    out = Path(out)
    crit_ids = sorted({k[: -len("__status")] for k in table.column_names if k.endswith("__status")})
    speeds = sorted({r["speed_kt"] for r in rows})
    per_speed = {}
    for s in speeds:
        rs = [r for r in rows if r["speed_kt"] == s]
        d = {"runs": len(rs), "pass_probability": sum(r["passed"] for r in rs) / len(rs)}
        for c in crit_ids:
            decided = [r for r in rs if r[f"{c}__status"] in ("pass", "fail", "warn")]
            if decided:
                d[c] = sum(r[f"{c}__status"] != "fail" for r in decided) / len(decided)
            mg = [r[f"{c}__margin"] for r in rs if r[f"{c}__margin"] is not None and not math.isnan(r[f"{c}__margin"])]
            if mg:
                d[f"{c}__min_margin"] = min(mg)
                d[f"{c}__median_margin"] = float(np.median(mg))
        per_speed[f"{s:g}"] = d
    worst = []
    for c in crit_ids:
        mg = [(r[f"{c}__margin"], r["run_id"]) for r in rows if not math.isnan(r[f"{c}__margin"] or math.nan)]
        mg.sort()
        worst.append({"criterion": c, "worst": [{"run_id": i, "margin": m} for m, i in mg[:5]]})
    lines = [
        f"# Campaign: {spec.scenario}, {spec.vehicles} vehicles x {len(speeds)} speeds",
        "",
        f"Perturbation {spec.distribution} +-{spec.spread * 100:g} % on {len(PERTURBED)} coefficients, "
        f"seed {spec.seed}, current up to {spec.current_kt:g} kt.",
        "",
        "| speed kt | runs | P(pass) | " + " | ".join(crit_ids) + " |",
        "|---|---|---|" + "---|" * len(crit_ids),
    ]
    for s, d in per_speed.items():
        lines.append(
            f"| {s} | {d['runs']} | {d['pass_probability']:.3f} | "
            + " | ".join(f"{d[c]:.3f}" if c in d else "-" for c in crit_ids)
            + " |"
        )
    lines += ["", "Smallest margin to each limit (metric units; negative: violated), per speed:", ""]
    lines.append("| criterion | " + " | ".join(per_speed) + " |")
    lines.append("|---|" + "---|" * len(per_speed))
    for c in crit_ids:
        cells = [f"{d[f'{c}__min_margin']:.3g}" if f"{c}__min_margin" in d else "-" for d in per_speed.values()]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines += ["", "Worst runs (re-fly with `sub-sil campaign --refly ID --out DIR`):", ""]
    for w in worst:
        if w["worst"]:
            lines.append(f"* {w['criterion']}: " + ", ".join(f"#{x['run_id']} ({x['margin']:.3g})" for x in w["worst"]))
    (out / "report.md").write_text("\n".join(lines) + "\n")
    fig, ax = plt.subplots(figsize=(7, 4))
    xs = [float(s) for s in per_speed]
    ax.plot(xs, [d["pass_probability"] for d in per_speed.values()], "k-o", label="all criteria")
    for c in crit_ids:
        ax.plot(xs, [d.get(c, math.nan) for d in per_speed.values()], "-", marker=".", label=c)
    ax.set_xlabel("speed, kt")
    ax.set_ylabel("pass probability")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True)
    ax.legend(fontsize=6)
    ax.set_title(f"{spec.scenario}: {spec.vehicles} vehicles, +-{spec.spread * 100:g} % {spec.distribution}")
    fig.tight_layout()
    fig.savefig(out / "pass_probability.png", dpi=100)
    plt.close(fig)
    return {
        "pass_probability": {s: d["pass_probability"] for s, d in per_speed.items()},
        "per_speed": per_speed,
        "worst": worst,
    }


def refly(out, run_id):
    """Fly run ``run_id`` of ``out/runs.parquet`` again through the scalar batch runner.

    Returns ``(stored row, fresh row)``: the same evaluation on the scalar run.
    """
    import pyarrow.parquet as pq  # noqa: PLC0415

    from sub_sim.environment import Environment  # noqa: PLC0415
    from sub_sim.plant import NonlinearPlant  # noqa: PLC0415
    from sub_sim.units import kt_to_fps  # noqa: PLC0415
    from sub_sim.vehicle import load_vehicle  # noqa: PLC0415

    from ..errors import ConfigError  # noqa: PLC0415
    from . import batch  # noqa: PLC0415

    out = Path(out)
    spec = CampaignSpec(**json.loads((out / "campaign.json").read_text()))
    t = pq.read_table(out / "runs.parquet")
    rows = [r for r in t.to_pylist() if r["run_id"] == int(run_id)]
    if not rows:
        raise ConfigError(f"{out}/runs.parquet has no run {run_id}")
    row = rows[0]
    sc = _scenario(spec)
    base = load_vehicle()
    factors = {k[2:]: v for k, v in row.items() if k.startswith("k_")}
    veh = base.with_coefficients(**{k: base.c[k] * f for k, f in factors.items()})
    env = Environment(
        current_north_fps=kt_to_fps(row["current_north_kt"]),
        current_east_fps=kt_to_fps(row["current_east_kt"]),
        noise_psi_rad=row["noise_heading_rad"],
        noise_z_ft=row["noise_depth_ft"],
        seed=row["noise_seed"],
    )
    run = batch.run(sc, speed_kt=row["speed_kt"], plant=NonlinearPlant(veh, environment=env), schedule="plant")
    fresh = evaluate(run, _criteria(spec))
    fresh["final_heading_deg"] = math.degrees(float(run.heading[-1]))
    fresh["final_depth_ft"] = float(run.depth[-1]) / 0.3048
    return row, fresh


def _same(a, b, tol=1e-6):
    """Equal figures: the same value, both NaN / None, or floats within ``tol`` (relative and absolute)."""
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return math.isclose(a, b, rel_tol=tol, abs_tol=tol)
    return a == b


def add_parser(sub):
    """The ``campaign`` sub-command of ``sub-sil``."""
    p = sub.add_parser("campaign", help="Monte Carlo campaign over perturbed vehicles (Dask, Parquet)")
    p.add_argument("--vehicles", type=int, default=None, help="vehicles per speed (N)")
    p.add_argument("--scenario", default=None, help="scenario name or path")
    p.add_argument("--speeds", default=None, help="comma-separated speeds, kt (default the scenario's)")
    p.add_argument("--duration-s", type=float, default=None, help="override the scenario's duration, s")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (every run's inputs derive from it)")
    p.add_argument("--spread", type=float, default=0.2, help="coefficient spread (0.2 = +-20 %%)")
    p.add_argument("--distribution", choices=DISTRIBUTIONS, default="uniform", help="perturbation law")
    p.add_argument("--current-kt", type=float, default=0.0, help="largest current, kt (random direction)")
    p.add_argument(
        "--noise-heading-deg", type=float, default=None, help="heading noise sd, deg (default the scenario's)"
    )
    p.add_argument("--noise-depth-ft", type=float, default=None, help="depth noise sd, ft (default the scenario's)")
    p.add_argument("--chunk", type=int, default=1000, help="vehicles per vectorized chunk (one Dask task)")
    p.add_argument("--criteria", default=None, help="criteria file name or path (default thesis)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://host:port")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster workers (0: in this process)")
    p.add_argument("--refly", type=int, default=None, help="fly this run id of --out again (scalar batch)")
    p.add_argument("--out", required=True, help="campaign directory")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.set_defaults(func=main)
    return p


def main(args):
    """Entry of ``sub-sil campaign``; returns the exit code."""
    from ..errors import ConfigError  # noqa: PLC0415
    from .scenarios import ScenarioError, load_scenario  # noqa: PLC0415

    try:
        if args.refly is not None:
            stored, fresh = refly(args.out, args.refly)
            keys = [k for k in fresh if k in stored]
            diff = {k: (stored[k], fresh[k]) for k in keys if not _same(stored[k], fresh[k])}
            res = {"run_id": args.refly, "stored": {k: stored[k] for k in keys}, "refly": fresh, "differs": diff}
            if args.json:
                print(json.dumps(res, default=str))
            else:
                for k in keys:
                    print(f"{k:40s} stored {stored[k]!s:>22}  refly {fresh[k]!s:>22}")
                print("same figures" if not diff else f"DIFFERENT: {sorted(diff)}")
            return 0 if not diff else 1
        if args.vehicles is None or args.scenario is None:
            raise ConfigError("campaign needs --vehicles and --scenario (or --refly ID)")
        sc = load_scenario(args.scenario)
        speeds = [sc.speed_kt] if args.speeds is None else [float(s) for s in args.speeds.split(",") if s.strip()]
        spec = CampaignSpec(
            scenario=args.scenario,
            vehicles=args.vehicles,
            speeds_kt=speeds,
            duration_s=args.duration_s,
            seed=args.seed,
            spread=args.spread,
            distribution=args.distribution,
            current_kt=args.current_kt,
            noise_heading_deg=args.noise_heading_deg,
            noise_depth_ft=args.noise_depth_ft,
            chunk=args.chunk,
            criteria=args.criteria,
        )
        summary = run_campaign(spec, args.out, scheduler=args.scheduler, workers=args.workers)
    except (ConfigError, ScenarioError, ValueError, OSError) as e:
        print(f"sub-sil campaign: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({k: v for k, v in summary.items() if k != "per_speed"}, default=str))
    else:
        print(
            f"{summary['runs']} runs in {summary['wall_s']:.1f} s ({summary['aggregate_x_real_time']:.0f}x real time); "
            f"report {Path(args.out) / 'report.md'}"
        )
    return 0
