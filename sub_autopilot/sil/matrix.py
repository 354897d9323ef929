"""The scenario matrix: the thesis's test cases over 5-30 kt, judged against the thesis.

For every speed of :data:`SPEEDS_KT` (the thesis's 5, 10, 20 kt designs, the
interpolated 6, 7, 8, 9, 12, 15, 18 kt of section 5.5, and 25, 30 kt) and every
scenario of :data:`SCENARIOS` (``step``: simultaneous 10 deg / 30 ft steps;
``turn``: 30 deg ramp over 100 s; ``dive``: 50 ft ramp over 100 s; section
4.7.2), plus the ``speed_ramp`` scenario (5 -> 30 kt with the orders held), the
matrix runs the case, computes the metrics, checks the criteria (default: the
thesis's chapter 3 specifications, :mod:`sub_autopilot.analysis.criteria`), and
writes into ``out_dir``:

* ``summary.md``: one row per speed, PASS/FAIL and the headline figures per
  scenario, the failures spelled out, and the backend that produced the runs;
* ``side_by_side.md``: every figure the thesis reports (sections 4.7, 5.2,
  5.5.1) next to ours (:mod:`sub_autopilot.analysis.thesis_figures`), with a second
  column where the same case is run with the thesis's own gains (its 20 kt design
  alone at 15/20/30 kt, its 5/10/20 kt interpolation at 7 and 15 kt);
* ``matrix.json``: every cell's metrics and criteria results;
* ``grid.png``: heading and depth changes of every cell against time;
* ``cells/<scenario>_<speed>kt.{md,json,png}``: the full report of each cell.

Backends
    ``graph``: each cell through the real node graph in lockstep mode
    (:func:`sub_autopilot.sil.runner.run`: the installed executables as separate
    ROS processes), a bag recorded per cell into ``out_dir/bags/`` and read back
    with :func:`sub_autopilot.analysis.bag.read_bag`.  (The graph runner does not
    support ``speed_profile`` yet: the speed-ramp cell is then an ERROR cell.)
    ``batch``: the same cores in one process (:func:`sub_autopilot.sil.batch.run`,
    no ROS).  The backend used is printed and written in every output.

Run lengths: the scenario's duration, extended to the thesis's run length for
that case (600 s at 7 kt, 400 s at 15 kt) and to at least 1.5 times the Table 3.2
settling time rounded up to 100 s (600 s at 5 kt), so that the settling
criterion can be decided.

Large orders (issue 10, beyond the thesis): at every matrix speed the cells of
:data:`LARGE_SCENARIOS` (90 and 180 deg turns and 300 and 500 ft depth changes
ordered as steps, and a 120 deg turn with a 200 ft depth change together), plus
the cells of :data:`EXTRA_CASES` (a +-20 deg zig-zag at 20 kt, a 90 deg turn
during the 5 -> 30 kt speed ramp), judged against ``config/criteria/large_orders.yaml``
(turn and depth rates, pitch, overshoot, end error, settling deadline, Table 3.3).
``--subset ci`` (:data:`SUBSETS`) is the few cells the test suite runs.

Gains and order handling: ``--schedule`` and ``--order-mode`` as for ``sub-sil run``
(default the ``plant`` schedule with the ``shaped`` orders).  The re-runs with the
thesis's own gains use the thesis order mode too, so they reproduce the thesis's
figures.

Variants (beyond the thesis): ``current`` (a steady 0.5 kt cross current from the
east), ``noise`` (seeded sensor noise, 0.1 deg heading and 0.5 ft depth RMS), and
a seeded Monte Carlo of perturbed vehicles (every linear hydrodynamic and control
coefficient scaled by an independent uniform factor in [0.8, 1.2]); each Monte
Carlo vehicle runs the ``step`` case at one matrix speed (vehicle i at
``SPEEDS_KT[i % 12]``), and the pass rate is reported.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "SPEEDS_KT",
    "SCENARIOS",
    "LARGE_SCENARIOS",
    "EXTRA_CASES",
    "SUBSETS",
    "BACKENDS",
    "VARIANTS",
    "Cell",
    "MatrixResult",
    "cell_duration_s",
    "run_cell",
    "run_matrix",
    "rejudge_bags",
    "write_outputs",
    "main",
    "perturbed_vehicle",
]

SPEEDS_KT = (5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 12.0, 15.0, 18.0, 20.0, 25.0, 30.0)
SCENARIOS = ("step", "turn", "dive")
#: Large-order cells at every matrix speed (issue 10), judged with config/criteria/large_orders.yaml.
LARGE_SCENARIOS = ("turn_90", "turn_180", "depth_300", "depth_500", "turn_depth")
#: Large-order cells at one speed each: (scenario, speed kt).
EXTRA_CASES = (("zigzag", 20.0), ("ramp_turn", 5.0))
#: Named subsets of cells ((scenario, speed kt), ...): ``ci`` is what the test suite runs.
SUBSETS = {
    "ci": (("turn_90", 30.0), ("depth_300", 10.0), ("turn_180", 20.0), ("step", 7.0), ("turn", 25.0), ("zigzag", 20.0)),
}
#: The criteria file of the large-order cells, and the cells judged by a file of their own.
LARGE_CRITERIA = "large_orders.yaml"
CELL_CRITERIA = {"zigzag": "zigzag.yaml"}
BACKENDS = ("graph", "batch")
VARIANTS = ("nominal", "current", "noise")

_BACKEND_TEXT = {
    "graph": "graph: the real ROS 2 node graph (separate processes, lockstep), one bag per cell",
    "batch": "batch: the same cores in one process (sub_autopilot.sil.batch.run), no ROS",
}


@dataclass
class Cell:
    """One case of the matrix."""

    scenario: str
    speed_kt: float
    variant: str = "nominal"
    backend: str = "batch"
    duration_s: float = 0.0
    run: object = None
    metrics: dict = field(default_factory=dict)
    results: list = field(default_factory=list)
    verdict: str = "ERROR"
    error: str = ""
    bag: str = ""
    wall_s: float = 0.0
    vehicle: str = ""

    @property
    def failures(self):
        """Failed criteria as short strings."""
        return [f"{r.id}={_num(r.value)} (limit {r.limit})" for r in self.results if r.status == "fail"]

    def as_dict(self):
        """JSON-ready summary (no arrays)."""
        from ..analysis.report import to_jsonable

        return to_jsonable(
            {
                "scenario": self.scenario,
                "speed_kt": self.speed_kt,
                "variant": self.variant,
                "backend": self.backend,
                "duration_s": self.duration_s,
                "verdict": self.verdict,
                "error": self.error,
                "bag": self.bag,
                "wall_s": self.wall_s,
                "vehicle": self.vehicle,
                "metrics": self.metrics,
                "criteria": [r.as_dict() for r in self.results],
            }
        )


@dataclass
class MatrixResult:
    """All cells of a matrix run."""

    cells: list
    backend: str
    variant: str
    criteria_path: str
    wall_s: float = 0.0
    monte_carlo: list = field(default_factory=list)
    thesis_gains: list = field(default_factory=list)

    @property
    def passed(self):
        """True when every nominal/variant cell passed (Monte Carlo reported separately)."""
        return all(c.verdict == "PASS" for c in self.cells)


def _num(v):
    if v is None:
        return "-"
    try:
        return f"{float(v):.3g}"
    except (TypeError, ValueError):
        return str(v)


# ---------------------------------------------------------------------------- cases


def cell_duration_s(scenario_name, speed_kt, base_s):
    """Run length of a cell, s (see the module docstring)."""
    from ..analysis.criteria import thesis_settle_time_s
    from ..analysis.thesis_figures import load_thesis_figures

    d = float(base_s)
    for e in load_thesis_figures()["entries"]:
        if (
            e["scenario"] == scenario_name
            and abs(float(e["speed_kt"]) - speed_kt) < 0.01
            and e.get("model", "nonlinear") == "nonlinear"
            and "run_length_s" in e
        ):
            d = max(d, float(e["run_length_s"]))
    if scenario_name in SCENARIOS:
        d = max(d, math.ceil(1.5 * thesis_settle_time_s(speed_kt) / 100.0) * 100.0)
    return d


def perturbed_vehicle(seed, spread=0.2, vehicle=None):
    """The default vehicle with every linear coefficient scaled by U(1 - spread, 1 + spread).

    Returns ``(Vehicle, factors)``; ``factors`` maps coefficient -> factor.  The linear
    coefficients are those of the vehicle file's ``linear`` section (Yv ... Ndr).
    """
    import yaml

    from sub_sim.vehicle import DEFAULT_VEHICLE_PATH, load_vehicle

    v = vehicle or load_vehicle()
    path = Path(v.path or DEFAULT_VEHICLE_PATH)
    names = list((yaml.safe_load(path.read_text(encoding="utf-8")) or {}).get("linear", {}))
    rng = np.random.default_rng(int(seed))
    factors = {n: float(rng.uniform(1.0 - spread, 1.0 + spread)) for n in names}
    return v.with_coefficients(**{n: v.c[n] * f for n, f in factors.items()}), factors


def _scenario_for(name, speed_kt, variant, duration_s):
    from .scenarios import load_scenario

    sc = load_scenario(name)
    changes = {"duration_s": float(duration_s)}
    if variant == "current":
        changes["current_east_kt"] = 0.5
    elif variant == "noise":
        changes.update(noise_heading_rad=math.radians(0.1), noise_depth_ft=0.5, seed=1)
    elif variant != "nominal":
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    return dataclasses.replace(sc, **changes)


def _run_batch(sc, speed_kt, plant, schedule=None, order_mode="shaped"):
    from . import batch

    return batch.run(sc, speed_kt, plant=plant, schedule=schedule, order_mode=order_mode)


def _as_schedule_file(files, out_dir):
    """One schedule file (``records: [...]``) for the controller node's ``schedule``:
    the file itself if it already is one, else a generated file listing the design records
    (absolute paths) in ``out_dir/schedules/``."""
    import yaml

    files = [Path(f).resolve() for f in files]
    if len(files) == 1:
        doc = yaml.safe_load(files[0].read_text(encoding="utf-8"))
        if isinstance(doc, dict) and "records" in doc:
            return files[0]
    d = Path(out_dir) / "schedules"
    d.mkdir(parents=True, exist_ok=True)
    p = d / ("_".join(f.stem for f in files) + "_schedule.yaml")
    p.write_text(
        yaml.safe_dump({"description": "generated by sub-sil matrix", "records": [str(f) for f in files]}),
        encoding="utf-8",
    )
    return p


def _run_graph(sc, speed_kt, out_dir, run_name, schedule=None, order_mode="shaped"):
    """One cell through the real node graph in lockstep (:func:`sub_autopilot.sil.runner.run`:
    the installed plant, controller, actuator and recorder as separate processes);
    returns (Run read back from the recorded bag, bag path)."""
    try:
        from . import runner
    except ImportError as e:
        raise RuntimeError(
            f"the graph backend needs sub_autopilot.sil.runner and rclpy: {e}; use --backend batch"
        ) from e
    from ..analysis.bag import read_bag

    bag_dir = Path(out_dir) / "bags"
    base, k = run_name, 1
    while (bag_dir / run_name).exists():  # the recorder never overwrites a bag
        k += 1
        run_name = f"{base}_{k}"
    if isinstance(schedule, (list, tuple)):
        schedule = str(_as_schedule_file(schedule, out_dir))
    res = runner.run(
        sc, speed_kt=speed_kt, bag_dir=bag_dir, run_name=run_name, schedule=schedule, order_mode=order_mode
    )
    return read_bag(res.bag), str(res.bag)


def run_cell(
    scenario,
    speed_kt,
    backend="batch",
    variant="nominal",
    criteria=None,
    out_dir=None,
    duration_s=None,
    plant=None,
    vehicle_label="",
    schedule=None,
    order_mode="shaped",
):
    """Run, measure and judge one case.

    Parameters
    ----------
    scenario : str
        Scenario name (``config/scenarios/<name>.yaml``).
    speed_kt : float
    backend : {"graph", "batch"}
    variant : {"nominal", "current", "noise"}
    criteria : Criteria, optional (default the thesis's)
    out_dir : path, optional
        Where the cell's report (and, for the graph backend, its bag) goes.
    duration_s : float, optional (default :func:`cell_duration_s`)
    plant : plant object, optional (batch only; e.g. a perturbed vehicle's NonlinearPlant)
    vehicle_label : str, optional
        Suffix of the cell's report files (Monte Carlo vehicle, thesis gains).
    schedule : str or list of path, optional
        Gains to use instead of the default schedule: a name of
        :data:`sub_autopilot.schedule.SCHEDULES`, a path, or design record files.
    order_mode : {"shaped", "thesis"}

    Returns
    -------
    Cell
        ``verdict`` PASS / FAIL, or ERROR with ``error`` set (the run could not be made).
    """
    from ..analysis.criteria import check, mark_incomplete
    from ..analysis.metrics import run_metrics
    from ..analysis.report import verdict, write_report
    from .scenarios import load_scenario

    base = load_scenario(scenario).duration_s
    dur = float(duration_s) if duration_s is not None else cell_duration_s(scenario, speed_kt, base)
    cell = Cell(
        scenario=scenario,
        speed_kt=float(speed_kt),
        variant=variant,
        backend=backend,
        duration_s=dur,
        vehicle=vehicle_label,
    )
    t0 = time.perf_counter()
    try:
        sc = _scenario_for(scenario, speed_kt, variant, dur)
        if backend == "batch":
            sched = schedule
            if isinstance(sched, (list, tuple)):
                from ..analysis.replay import load_schedule

                sched = load_schedule(sched)
            run = _run_batch(sc, speed_kt, plant if plant is not None else "nonlinear", sched, order_mode)
        elif backend == "graph":
            if plant is not None:
                raise ValueError("a perturbed plant needs the batch backend")
            run, cell.bag = _run_graph(
                sc,
                speed_kt,
                Path(out_dir or "."),
                f"{scenario}_{speed_kt:g}kt_{variant}" + (f"_{vehicle_label}" if vehicle_label else ""),
                schedule,
                order_mode,
            )
        else:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        run.meta.setdefault("scenario", scenario)
        run.meta["speed_kt"] = float(speed_kt)
        run.meta["backend"] = backend
        run.meta["variant"] = variant
        cell.run = run
        cell.metrics = run_metrics(run)
        cell.results = mark_incomplete(check(cell.metrics, criteria), cell.metrics, run.meta)
        cell.verdict = verdict(cell.results)
        if out_dir is not None:
            stem = (
                f"{scenario}_{speed_kt:g}kt"
                + ("" if variant == "nominal" else f"_{variant}")
                + (f"_{vehicle_label}" if vehicle_label else "")
            )
            write_report(
                run,
                cell.metrics,
                cell.results,
                Path(out_dir) / "cells",
                stem=stem,
                criteria_name=getattr(criteria, "path", "thesis"),
                plot=not vehicle_label.startswith("mc"),
            )
    except Exception as e:  # a cell that cannot run is reported, the matrix goes on
        cell.verdict = "ERROR"
        cell.error = f"{type(e).__name__}: {e}"
    cell.wall_s = time.perf_counter() - t0
    return cell


# ---------------------------------------------------------------------------- the matrix


class _Progress:
    """A text progress bar on stderr (one line per step when stderr is not a terminal)."""

    def __init__(self, total, enabled=True, stream=None):
        self.total, self.n, self.enabled = total, 0, enabled
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, label, verdict=""):
        self.n += 1
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.n / max(self.total, 1))
        el = time.perf_counter() - self.t0
        eta = el / self.n * (self.total - self.n)
        line = (
            f"[{'#' * filled}{'.' * (width - filled)}] {self.n}/{self.total} {label} "
            f"{verdict}  {el:.0f} s elapsed, ~{eta:.0f} s left"
        )
        if self.tty:
            self.stream.write("\r" + line.ljust(110))
            if self.n == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def run_matrix(
    speeds=SPEEDS_KT,
    scenarios=SCENARIOS + LARGE_SCENARIOS,
    speed_ramp=True,
    backend="graph",
    variant="nominal",
    criteria_path=None,
    out_dir=None,
    progress=True,
    monte_carlo=0,
    seed=0,
    thesis_gains=True,
    extra_cases=EXTRA_CASES,
    cases=None,
    schedule=None,
    order_mode="shaped",
    large_criteria_path=None,
):
    """Run the matrix and write its outputs (see the module docstring).

    Parameters
    ----------
    speeds : iterable of float, kt
    scenarios : iterable of str
    speed_ramp : bool
        Also run the ``speed_ramp`` scenario (5 -> 30 kt, orders held).
    backend : {"graph", "batch"}
    variant : {"nominal", "current", "noise"}
    criteria_path : path, optional (default the thesis's chapter 3 file)
        Criteria of the thesis's cells.
    large_criteria_path : path, optional (default ``config/criteria/large_orders.yaml``)
        Criteria of the large-order cells (:data:`LARGE_SCENARIOS`, :data:`EXTRA_CASES`).
    extra_cases : sequence of (scenario, speed)
        One-speed cells run as well (default :data:`EXTRA_CASES`).
    cases : sequence of (scenario, speed), optional
        Run exactly these cells instead (``speeds``, ``scenarios``, ``speed_ramp`` and
        ``extra_cases`` are then ignored), e.g. ``SUBSETS["ci"]``.
    schedule, order_mode
        Gains and order handling of every cell but the thesis-gain re-runs (see :func:`run_cell`).
    out_dir : path, optional (default ``bags/matrix-<backend>-<variant>-<UTC time>``)
    progress : bool
        Progress bar on stderr.
    monte_carlo : int
        Number of perturbed vehicles (batch backend only; 0 = none).
    seed : int
        Seed of the first Monte Carlo vehicle (vehicle i uses seed + i).
    thesis_gains : bool
        Also run the cases the thesis reports with the thesis's own gains (its 20 kt design
        alone at 15, 20, 30 kt; its 5/10/20 kt interpolation at 7 and 15 kt), for the
        ``ours, thesis gains`` column of the side-by-side table (reported apart, not part
        of the verdict).

    Returns
    -------
    (MatrixResult, dict of output paths)
    """
    from ..analysis.criteria import load_criteria
    from .scenarios import load_scenario

    crit = load_criteria(criteria_path)
    large_crit = _large_criteria(large_criteria_path)
    if out_dir is None:
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        out_dir = Path("bags") / f"matrix-{backend}-{variant}-{stamp}"
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if cases is not None:
        cases = [(str(sc), float(sp)) for sc, sp in cases]
        scenarios = tuple(dict.fromkeys(sc for sc, _ in cases))
        speeds = tuple(dict.fromkeys(sp for _, sp in cases))
    else:
        cases = [(sc, float(sp)) for sp in speeds for sc in scenarios]
        if speed_ramp:
            cases.append(("speed_ramp", 5.0))
        cases += [(sc, float(sp)) for sc, sp in extra_cases]
    for name in dict.fromkeys(sc for sc, _ in cases):
        load_scenario(name)  # an unknown scenario is a usage error before anything runs
    if monte_carlo and backend != "batch":
        raise ValueError("the Monte Carlo of perturbed vehicles needs --backend batch")
    tg_cases = []
    if thesis_gains:
        from ..analysis.thesis_figures import thesis_gains_cases

        sp_set = {float(s) for s in speeds}
        tg_cases = [c for c in thesis_gains_cases() if c[0] in scenarios and any(abs(c[1] - s) < 0.01 for s in sp_set)]
    bar = _Progress(len(cases) + len(tg_cases) + int(monte_carlo), progress)
    t0 = time.perf_counter()
    cells = []
    for sc, sp in cases:
        c = run_cell(
            sc,
            sp,
            backend=backend,
            variant=variant,
            criteria=_criteria_for(sc, crit, large_crit),
            out_dir=out,
            schedule=schedule,
            order_mode=order_mode,
        )
        cells.append(c)
        bar.update(f"{sc} {sp:g} kt", c.verdict)
    tg = []
    for sc, sp, gains, files in tg_cases:
        label = "thesis_" + Path(files[0]).stem.replace("thesis_", "")
        c = run_cell(
            sc,
            sp,
            backend=backend,
            variant=variant,
            criteria=crit,
            out_dir=out,
            vehicle_label=label,
            schedule=files,
            order_mode="thesis",
        )
        c.vehicle = gains
        tg.append(c)
        bar.update(f"{sc} {sp:g} kt with the thesis's {gains} gains", c.verdict)
    mc = []
    if monte_carlo:
        from sub_sim.plant import NonlinearPlant

        for i in range(int(monte_carlo)):
            sp = SPEEDS_KT[i % len(SPEEDS_KT)]
            veh, factors = perturbed_vehicle(seed + i)
            c = run_cell(
                "step",
                sp,
                backend="batch",
                variant=variant,
                criteria=crit,
                out_dir=out,
                plant=NonlinearPlant(vehicle=veh),
                vehicle_label=f"mc{seed + i:03d}",
                schedule=schedule,
                order_mode=order_mode,
            )
            c.metrics = dict(c.metrics, coefficient_factors=factors)
            mc.append(c)
            bar.update(f"Monte Carlo vehicle {i + 1} (step {sp:g} kt)", c.verdict)
    res = MatrixResult(
        cells=cells,
        backend=backend,
        variant=variant,
        criteria_path=crit.path,
        wall_s=time.perf_counter() - t0,
        monte_carlo=mc,
        thesis_gains=tg,
    )
    return res, write_outputs(res, out)


def is_large(scenario) -> bool:
    """True for the large-order cells (judged with the large-orders criteria)."""
    return scenario in LARGE_SCENARIOS or scenario in {sc for sc, _ in EXTRA_CASES}


def _large_criteria(path=None):
    from ..analysis.criteria import criteria_path, load_criteria

    return load_criteria(path if path is not None else criteria_path(LARGE_CRITERIA))


def _criteria_for(scenario, crit, large_crit):
    """The criteria a cell is judged with: its own file (:data:`CELL_CRITERIA`), the large-order
    file, or the thesis's."""
    if scenario in CELL_CRITERIA:
        from ..analysis.criteria import criteria_path, load_criteria

        return load_criteria(criteria_path(CELL_CRITERIA[scenario]))
    return large_crit if is_large(scenario) else crit


def _is_bag_dir(p):
    """A rosbag2 bag directory: ``metadata.yaml``, or (a killed recorder's) ``<name>_<n>.mcap`` files."""
    return p.is_dir() and ((p / "metadata.yaml").is_file() or any(p.glob(f"{glob_escape(p.name)}_[0-9]*.mcap")))


def glob_escape(name):
    import glob

    return glob.escape(name)


def bag_paths(specs):
    """The bags named by ``specs`` (paths or glob patterns, a str or a list): a bag directory or a
    ``.mcap``/``.db3`` file is itself; any other directory stands for the bags in it (a
    matrix's ``bags/``).  Sorted by name, each once; FileNotFoundError if a spec names nothing."""
    import glob

    out = {}
    for spec in [specs] if isinstance(specs, (str, Path)) else list(specs):
        matches = [Path(m) for m in sorted(glob.glob(str(spec)))] or ([Path(spec)] if Path(spec).exists() else [])
        if not matches:
            raise FileNotFoundError(f"--from-bags {spec}: no such bag, directory or matching path")
        for m in matches:
            if m.is_file() and m.suffix in (".mcap", ".db3"):
                out[m.stem] = m
            elif _is_bag_dir(m):
                out[m.name] = m
            elif m.is_dir():
                for c in sorted(m.iterdir()):
                    if (c.is_file() and c.suffix in (".mcap", ".db3")) or _is_bag_dir(c):
                        out.setdefault(c.stem if c.is_file() else c.name, c)
    return [out[k] for k in sorted(out)]


def rejudge_bags(bag_dir, out_dir=None, criteria_path=None, progress=True, large_criteria_path=None):
    """Re-judge the bags of an earlier graph matrix (``<out>/bags/<scenario>_<speed>kt_<variant>
    [_<label>]``, bag directories or ``.mcap`` files) without running anything: new criteria, or
    a fixed analysis.  ``bag_dir``: a directory of bags, or paths / glob patterns
    (:func:`bag_paths`).

    Returns ``(MatrixResult, paths)`` like :func:`run_matrix` (backend ``graph``; cells whose
    label starts with ``thesis_`` go to ``thesis_gains``).
    """
    import re

    from ..analysis.bag import read_bag
    from ..analysis.criteria import check, load_criteria, mark_incomplete
    from ..analysis.metrics import run_metrics
    from ..analysis.report import verdict, write_report

    crit = load_criteria(criteria_path)
    large_crit = _large_criteria(large_criteria_path)
    files = bag_paths(bag_dir)
    first = Path(bag_dir if isinstance(bag_dir, (str, Path)) else list(bag_dir)[0])
    out = (
        Path(out_dir)
        if out_dir is not None
        else (first if first.is_dir() and not _is_bag_dir(first) else first.parent).parent
    )
    pat = re.compile(
        r"^(?P<sc>[a-z0-9_]+?)_(?P<sp>[0-9.]+)kt_(?P<var>nominal|current|noise)"
        r"(?:_(?P<label>.+?))?(?:_\d+)?$"
    )
    bar = _Progress(len(files), progress)
    cells, tg, variant = [], [], "nominal"
    t0 = time.perf_counter()
    for f in files:
        stem = f.stem if f.is_file() else f.name
        m = pat.match(stem)
        if not m:
            bar.update(f"{f.name} (name not understood, skipped)")
            continue
        variant = m["var"]
        c = Cell(
            scenario=m["sc"],
            speed_kt=float(m["sp"]),
            variant=variant,
            backend="graph",
            bag=str(f),
            vehicle=m["label"] or "",
        )
        try:
            run = read_bag(f)
            run.meta["speed_kt"] = c.speed_kt
            c.run, c.duration_s = run, float(run.t[-1] - run.t[0])
            c.metrics = run_metrics(run)
            cr = _criteria_for(c.scenario, crit, large_crit)
            c.results = mark_incomplete(check(c.metrics, cr), c.metrics, run.meta)  # a cut bag: INCOMPLETE
            c.verdict = verdict(c.results)
            write_report(run, c.metrics, c.results, out / "cells", stem=stem, criteria_name=cr.path)
        except Exception as e:  # an unreadable bag is an ERROR cell
            c.error = f"{type(e).__name__}: {e}"
        if c.vehicle.startswith("thesis_"):
            gains = {"thesis_20kt": "20 kt"}.get(c.vehicle)
            if gains is None:
                gains = "scheduled (5/10 kt)" if c.speed_kt < 10 else "scheduled (10/20 kt)"
            c.vehicle = gains
            tg.append(c)
        else:
            cells.append(c)
        bar.update(f"{f.name}", c.verdict)
    res = MatrixResult(
        cells=cells,
        backend="graph",
        variant=variant,
        criteria_path=crit.path,
        wall_s=time.perf_counter() - t0,
        thesis_gains=tg,
    )
    return res, write_outputs(res, out)


# ---------------------------------------------------------------------------- outputs


def _cell_text(c):
    if c.verdict == "ERROR":
        return f"ERROR ({c.error[:60]})"
    m = c.metrics
    if c.scenario == "step":
        s = (
            f"{c.verdict}: settle {_num(m.get('heading_settle_s'))} / "
            f"{_num(m.get('depth_settle_s'))} s (spec {_num(m.get('spec_time_s'))}), "
            f"end err {_num(m.get('heading_error_pct_end'))} / {_num(m.get('depth_error_pct_end'))} %"
        )
    elif c.scenario == "turn":
        s = (
            f"{c.verdict}: depth exc. {_num(m.get('max_depth_excursion_ft'))} ft, "
            f"end err {_num(m.get('heading_error_pct_end'))} %"
        )
    elif c.scenario == "dive":
        s = (
            f"{c.verdict}: hdg dev. {_num(m.get('max_heading_deviation_deg'))} deg, "
            f"overshoot {_num(m.get('depth_overshoot_ft'))} ft"
        )
    elif is_large(c.scenario):
        parts = []
        if m.get("n_heading_orders"):
            parts.append(
                f"turn {_num(m.get('heading_mean_rate_deg_s'))} deg/s, over {_num(m.get('heading_overshoot_deg'))} deg"
            )
        if m.get("n_depth_orders"):
            parts.append(
                f"dive {_num(m.get('depth_mean_rate_ft_s'))} ft/s, over {_num(m.get('depth_overshoot_ft'))} ft"
            )
        if m.get("depth_hold_max_deviation_ft") is not None:
            parts.append(f"depth exc. {_num(m.get('depth_hold_max_deviation_ft'))} ft")
        if m.get("max_heading_deviation_deg") is not None:
            parts.append(f"hdg dev. {_num(m.get('max_heading_deviation_deg'))} deg")
        parts.append(f"pitch {_num(m.get('max_pitch_deg'))} deg")
        s = f"{c.verdict}: " + ", ".join(parts)
    else:
        s = (
            f"{c.verdict}: held hdg dev. {_num(m.get('heading_hold_max_deviation_deg'))} deg, "
            f"depth dev. {_num(m.get('depth_hold_max_deviation_ft'))} ft"
        )
    return s


def summary_markdown(res):
    """The summary table (Markdown)."""
    lines = [
        f"# Scenario matrix ({res.variant})",
        "",
        f"- backend: **{_BACKEND_TEXT.get(res.backend, res.backend)}**",
        f"- criteria: {res.criteria_path}",
        f"- cells: {len(res.cells)}, passed {sum(c.verdict == 'PASS' for c in res.cells)}, "
        f"failed {sum(c.verdict == 'FAIL' for c in res.cells)}, "
        f"errors {sum(c.verdict == 'ERROR' for c in res.cells)}; wall time {res.wall_s:.0f} s",
        f"- **verdict: {'PASS' if res.passed else 'FAIL'}**",
        "",
        "Settle times heading / depth, s (Table 3.2 spec at the speed); errors at the end in % "
        "of the change; excursions and deviations are the largest during the maneuver.",
        "",
    ]
    scen = [s for s in SCENARIOS if any(c.scenario == s for c in res.cells)]
    if scen:
        lines += ["| speed (kt) | " + " | ".join(scen) + " |", "|---|" + "---|" * len(scen)]
    else:
        lines += ["(no step/turn/dive cells in this run)"]
    speeds = sorted({c.speed_kt for c in res.cells if c.scenario in SCENARIOS})
    for sp in speeds:
        row = [f"{sp:g}"]
        for s in scen:
            cs = [c for c in res.cells if c.scenario == s and c.speed_kt == sp]
            row.append(_cell_text(cs[0]) if cs else "-")
        lines.append("| " + " | ".join(row) + " |")
    large = [s for s in LARGE_SCENARIOS if any(c.scenario == s for c in res.cells)]
    if large:
        lines += [
            "",
            "## Large orders (config/criteria/large_orders.yaml)",
            "",
            "Mean rates over 10-90 % of the change; overshoots; depth excursion while the depth is "
            "held during a turn; largest |pitch|.",
            "",
            "| speed (kt) | " + " | ".join(large) + " |",
            "|---|" + "---|" * len(large),
        ]
        for sp in sorted({c.speed_kt for c in res.cells if c.scenario in large}):
            row = [f"{sp:g}"]
            for s in large:
                cs = [c for c in res.cells if c.scenario == s and c.speed_kt == sp]
                row.append(_cell_text(cs[0]) if cs else "-")
            lines.append("| " + " | ".join(row) + " |")
    others = [c for c in res.cells if c.scenario not in SCENARIOS and c.scenario not in LARGE_SCENARIOS]
    for c in others:
        lines += ["", f"**{c.scenario}** ({c.duration_s:g} s): {_cell_text(c)}"]
    warns = [(c, r) for c in res.cells for r in c.results if r.status == "warn"]
    if warns:
        lines += ["", "## Warnings (criteria of severity warn; the verdict is unchanged)", ""]
        for c, r in warns:
            lines.append(f"- {c.scenario} {c.speed_kt:g} kt: {r.id}={_num(r.value)} (limit {r.limit}; {r.source})")
    bad = [c for c in res.cells if c.verdict != "PASS"]
    if bad:
        lines += ["", "## Failures", ""]
        for c in bad:
            what = c.error if c.verdict == "ERROR" else "; ".join(c.failures)
            lines.append(f"- {c.scenario} {c.speed_kt:g} kt: {what}")
    if res.thesis_gains:
        lines += [
            "",
            "## The thesis's own gains on our plant (not part of the verdict)",
            "",
            "| case | gains | verdict | failures |",
            "|---|---|---|---|",
        ]
        for c in res.thesis_gains:
            lines.append(
                f"| {c.scenario} {c.speed_kt:g} kt | {c.vehicle} | {c.verdict} | {c.error or '; '.join(c.failures)} |"
            )
    if res.monte_carlo:
        n = len(res.monte_carlo)
        ok = sum(c.verdict == "PASS" for c in res.monte_carlo)
        lines += [
            "",
            "## Monte Carlo of perturbed vehicles",
            "",
            f"{n} seeded vehicles, every linear coefficient x U(0.8, 1.2), step case at "
            f"speed SPEEDS_KT[i % 12]: **pass rate {ok}/{n} = {100.0 * ok / n:.0f} %**",
            "",
            "| vehicle | speed (kt) | verdict | failures |",
            "|---|---|---|---|",
        ]
        for c in res.monte_carlo:
            lines.append(f"| {c.vehicle} | {c.speed_kt:g} | {c.verdict} | {c.error or '; '.join(c.failures)} |")
    return "\n".join(lines) + "\n"


def grid_plot(res, path):
    """PNG grid of every cell: heading change (deg, left axis) and depth change (ft, right axis)
    against time.  Rows: one per speed of the thesis's cases (columns :data:`SCENARIOS`), then
    the other cells (large orders, the speed ramp, the extra cases) in further rows.  Returns
    the path and the figure's axes as ``{(scenario, speed): (heading axis, depth axis)}``
    (:func:`grid_axes`)."""
    p, _ = grid_axes(res, path)
    return p


def grid_axes(res, path):
    """:func:`grid_plot` returning ``(path, {(scenario, speed_kt): (heading ax, depth ax)})``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sub_sim.units import m_to_ft

    if not res.cells:
        return None, {}
    scen = [s for s in SCENARIOS if any(c.scenario == s for c in res.cells)]
    speeds = sorted({c.speed_kt for c in res.cells if c.scenario in SCENARIOS})
    ncol = max(len(scen), 3)
    slots = [[(s, sp) for s in scen] for sp in speeds]
    others = [(c.scenario, c.speed_kt) for c in res.cells if c.scenario not in SCENARIOS]
    for k in range(0, len(others), ncol):
        slots.append(others[k : k + ncol])
    fig, axes = plt.subplots(len(slots), ncol, figsize=(4.4 * ncol, 2.0 * len(slots)), squeeze=False)
    out = {}
    for i, row in enumerate(slots):
        for j in range(ncol):
            ax = axes[i][j]
            if j >= len(row):
                ax.set_axis_off()
                continue
            s, sp = row[j]
            cs = [c for c in res.cells if c.scenario == s and c.speed_kt == sp]
            c = cs[0] if cs else None
            title = f"{s} {sp:g} kt: {c.verdict if c else '-'}"
            ax.set_title(title, fontsize=8, color="k" if c is not None and c.verdict == "PASS" else "r")
            if c is None or c.run is None or np.size(c.run.t) == 0:
                ax.text(0.5, 0.5, c.verdict if c else "-", ha="center", transform=ax.transAxes)
                continue
            r = c.run
            ax2 = ax.twinx()
            ax.plot(r.t, np.degrees(r.heading - r.heading[0]), color="tab:blue", lw=0.9)
            ax2.plot(r.t, m_to_ft(r.depth - r.depth[0]), color="tab:orange", lw=0.9)
            ax.set_ylabel("heading change (deg)", fontsize=6, color="tab:blue")
            ax2.set_ylabel("depth change (ft, down)", fontsize=6, color="tab:orange")
            ax.set_xlabel("time (s)", fontsize=6)
            for a in (ax, ax2):
                a.tick_params(labelsize=6)
            ax.grid(True, alpha=0.3)
            out[(s, sp)] = (ax, ax2)
    fig.suptitle(
        f"Scenario matrix ({res.variant}, backend {res.backend}): heading (blue, deg) and depth (orange, ft)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / max(len(slots), 1)))
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return Path(path), out


def write_outputs(res, out_dir):
    """Write summary.md, side_by_side.md, matrix.json and grid.png; returns their paths."""
    from ..analysis.report import to_jsonable
    from ..analysis.thesis_figures import side_by_side, side_by_side_markdown

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"summary": out / "summary.md", "side_by_side": out / "side_by_side.md", "json": out / "matrix.json"}
    paths["summary"].write_text(summary_markdown(res), encoding="utf-8")
    runs = {(c.scenario, c.speed_kt): c.run for c in res.cells if c.run is not None and c.variant == res.variant}
    tg_runs = {(c.scenario, c.speed_kt, c.vehicle): c.run for c in res.thesis_gains if c.run is not None}
    rows = side_by_side(runs, thesis_gain_runs=tg_runs)
    head = [
        f"# Side by side with the thesis ({res.variant}, backend {res.backend})",
        "",
        "Thesis: Milliken 1984, nonlinear simulations (sections 4.7.4-4.7.5, 5.2.2-5.2.3, "
        "5.5.1).  Ours: the matrix cell of the same scenario and speed (scheduled gains; "
        "above 20 kt the 20 kt design, as in the thesis).  Note the thesis's 5.2.2 runs use "
        "the 20 kt gains at 15 kt ('thesis gains' column).  'ours, thesis gains': the same "
        "case run with the thesis's own gains (config/designs/thesis_20kt.yaml, or "
        "thesis_schedule.yaml for 5.5.1).",
        "",
        "",
    ]
    paths["side_by_side"].write_text("\n".join(head) + side_by_side_markdown(rows), encoding="utf-8")
    paths["json"].write_text(
        json.dumps(
            to_jsonable(
                {
                    "backend": res.backend,
                    "variant": res.variant,
                    "criteria": res.criteria_path,
                    "passed": res.passed,
                    "wall_s": res.wall_s,
                    "cells": [c.as_dict() for c in res.cells],
                    "monte_carlo": [c.as_dict() for c in res.monte_carlo],
                    "thesis_gains": [c.as_dict() for c in res.thesis_gains],
                    "side_by_side": rows,
                }
            ),
            indent=1,
        ),
        encoding="utf-8",
    )
    g = grid_plot(res, out / "grid.png")
    if g is not None:
        paths["grid"] = g
    return paths


# ---------------------------------------------------------------------------- before / after

#: Figures of a large-order cell in the before/after table: (label, metric key, format).
_COMPARE_FIGS = (
    ("turn deg/s", "heading_mean_rate_deg_s", ".2f"),
    ("hdg over deg", "heading_overshoot_deg", ".1f"),
    ("depth exc ft", "depth_hold_max_deviation_ft", ".1f"),
    ("dive ft/s", "depth_mean_rate_ft_s", ".2f"),
    ("depth over ft", "depth_overshoot_ft", ".1f"),
    ("hdg dev deg", "max_heading_deviation_deg", ".2f"),
    ("pitch deg", "max_pitch_deg", ".1f"),
)


def _end_errors(m):
    """Largest absolute end errors of a cell's orders: (heading deg, depth ft), None when absent."""
    out = {"heading": None, "depth": None}
    for o in m.get("orders") or []:
        e = o.get("error_end")
        if e is None or o.get("shape") == "hold":
            continue
        out[o["kind"]] = max(abs(e), out[o["kind"]] or 0.0)
    return out["heading"], out["depth"]


def compare_markdown(before, after, title="Before / after"):
    """A Markdown table of the cells two matrices share: verdict and headline figures of each.

    ``before`` and ``after`` are the ``matrix.json`` documents of two runs (e.g. the first
    release's gains in the thesis order mode, and the defaults).  Figures that do not apply to
    a cell are blank.
    """

    def cells(doc):
        return {(c["scenario"], float(c["speed_kt"])): c for c in doc["cells"]}

    b, a = cells(before), cells(after)
    keys = sorted(set(a) & set(b), key=lambda k: (k[0], k[1]))

    def fig(c, key, fmt):
        v = (c.get("metrics") or {}).get(key)
        return "" if v is None else format(float(v), fmt)

    def ends(c):
        h, z = _end_errors(c.get("metrics") or {})
        return " / ".join("" if v is None else f"{v:.1f}" for v in (h, z))

    head = ["case", "kt"] + [f"{lab}" for lab, _, _ in _COMPARE_FIGS] + ["end err deg / ft", "verdict"]
    lines = [
        f"## {title}",
        "",
        f"before: {before.get('backend')} backend; after: {after.get('backend')} backend; "
        "each figure: before -> after; verdicts by each cell's criteria (large orders: "
        "config/criteria/large_orders.yaml).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for k in keys:
        cb, ca = b[k], a[k]
        row = [k[0], f"{k[1]:g}"]
        for _lab, key, fmt in _COMPARE_FIGS:
            x, y = fig(cb, key, fmt), fig(ca, key, fmt)
            row.append(f"{x} -> {y}" if (x or y) else "")
        row.append(f"{ends(cb)} -> {ends(ca)}")
        row.append(f"{cb['verdict']} -> **{ca['verdict']}**")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- CLI


def _parse_list(text, conv):
    return [conv(x) for x in str(text).split(",") if x.strip()]


def main(argv=None):
    """``sub-sil matrix`` (also ``python -m sub_autopilot.sil.matrix``); returns the exit code.

    Exit codes: 0 every cell passed; 1 a cell failed a criterion; 2 usage error;
    3 a cell could not be run (ERROR).
    """
    from .cli import add_gain_options

    ap = argparse.ArgumentParser(
        prog="sub-sil matrix",
        description="Run the thesis's test cases (step, turn, dive) and the large orders (90/180 deg "
        "turns, 300/500 ft depth changes, both together, a zig-zag, a turn in the speed "
        "ramp) at 5-30 kt plus a 5 -> 30 kt speed ramp, judge them against the thesis's "
        "chapter 3 specifications and the large-order targets, and write a summary, a "
        "grid of plots and a side-by-side table with the thesis.",
    )
    ap.add_argument(
        "--backend",
        choices=BACKENDS,
        default="graph",
        help="graph: the real node graph (default); batch: in-process cores, no ROS",
    )
    ap.add_argument("--speeds", default=",".join(f"{s:g}" for s in SPEEDS_KT), help="comma-separated speeds, kt")
    ap.add_argument(
        "--scenarios",
        default=",".join(SCENARIOS + LARGE_SCENARIOS),
        help="comma-separated scenarios run at every speed (default: the thesis's cases and the large orders)",
    )
    ap.add_argument(
        "--subset",
        choices=sorted(SUBSETS),
        help="run a named set of cells instead (ci: the few cells the test suite runs)",
    )
    ap.add_argument("--no-speed-ramp", action="store_true", help="skip the 5 -> 30 kt speed ramp")
    ap.add_argument(
        "--no-extra",
        action="store_true",
        help="skip the one-speed large-order cells (zig-zag at 20 kt, turn in the speed ramp)",
    )
    ap.add_argument(
        "--variant",
        choices=VARIANTS,
        default="nominal",
        help="nominal; current: a steady 0.5 kt cross current from the east; noise: seeded "
        "sensor noise (0.1 deg heading, 0.5 ft depth RMS)",
    )
    ap.add_argument(
        "--monte-carlo",
        type=int,
        default=0,
        metavar="N",
        help="also N seeded perturbed vehicles (+-20%% linear coefficients; batch)",
    )
    ap.add_argument(
        "--seed", type=int, default=0, help="seed of the first Monte Carlo vehicle (vehicle i uses seed + i)"
    )
    ap.add_argument("--criteria", help="criteria YAML of the thesis's cases (default config/criteria/thesis.yaml)")
    ap.add_argument(
        "--large-criteria", help="criteria YAML of the large-order cells (default config/criteria/large_orders.yaml)"
    )
    ap.add_argument("--out", help="output directory (default bags/matrix-<backend>-<variant>-<time>)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    ap.add_argument(
        "--no-thesis-gains", action="store_true", help="skip re-running the thesis's cases with the thesis's own gains"
    )
    ap.add_argument(
        "--from-bags",
        nargs="+",
        metavar="BAG",
        help="run nothing: re-judge the bags of an earlier graph matrix: its bags/ directory, bag "
        "directories, .mcap files or glob patterns (quoted), e.g. 'OUT/bags/step_*'",
    )
    ap.add_argument(
        "--compare",
        nargs=2,
        metavar=("BEFORE", "AFTER"),
        help="run nothing: print the before/after table of two matrix outputs (directories or their matrix.json files)",
    )
    add_gain_options(ap)
    a = ap.parse_args(argv)
    if a.compare:
        docs = []
        for p in a.compare:
            f = Path(p) / "matrix.json" if Path(p).is_dir() else Path(p)
            try:
                docs.append(json.loads(f.read_text(encoding="utf-8")))
            except (OSError, ValueError) as e:
                print(f"sub-sil matrix: --compare: cannot read {f}: {e}", file=sys.stderr)
                return 2
        print(compare_markdown(*docs), end="")
        return 0
    if a.from_bags:
        from ..analysis.criteria import CriteriaError

        try:
            res, paths = rejudge_bags(a.from_bags, a.out, a.criteria, not a.no_progress, a.large_criteria)
        except CriteriaError as e:
            print(f"sub-sil matrix: criteria: {e}", file=sys.stderr)
            return 2
        except FileNotFoundError as e:
            print(f"sub-sil matrix: {e}", file=sys.stderr)
            return 2
        print(summary_markdown(res))
        print("outputs: " + ", ".join(str(p) for p in paths.values()))
        if any(c.verdict == "ERROR" for c in res.cells):
            return 3
        return 0 if res.passed else 1
    try:
        speeds = _parse_list(a.speeds, float)
        scen = _parse_list(a.scenarios, str)
    except ValueError as e:
        ap.error(f"bad --speeds: {e}")
    bad = [s for s in speeds if not 5.0 <= s <= 30.0]
    if bad:
        ap.error(f"speeds must be in 5..30 kt, got {bad}")
    if a.monte_carlo < 0 or (a.monte_carlo and a.backend != "batch"):
        ap.error("--monte-carlo N needs N >= 0 and --backend batch")
    from ..analysis.criteria import CriteriaError
    from ..schedule import SCHEDULES, load_schedule
    from .scenarios import ScenarioError, load_scenario

    try:
        for name in dict.fromkeys(c for c, _ in SUBSETS[a.subset]) if a.subset else scen:
            load_scenario(name)
        if a.schedule is not None and a.schedule not in SCHEDULES:
            load_schedule(a.schedule)  # its records too: a bad one is a usage error, not 114 ERROR cells
    except (ScenarioError, ValueError) as e:
        print(f"sub-sil matrix: {e}", file=sys.stderr)
        return 2
    try:
        res, paths = run_matrix(
            speeds,
            scen,
            not a.no_speed_ramp,
            a.backend,
            a.variant,
            a.criteria,
            a.out,
            not a.no_progress,
            a.monte_carlo,
            a.seed,
            not a.no_thesis_gains,
            extra_cases=() if a.no_extra else EXTRA_CASES,
            cases=SUBSETS[a.subset] if a.subset else None,
            schedule=a.schedule,
            order_mode=a.order_mode,
            large_criteria_path=a.large_criteria,
        )
    except CriteriaError as e:
        print(f"sub-sil matrix: criteria: {e}", file=sys.stderr)
        return 2
    print(summary_markdown(res))
    print(f"backend: {res.backend}")
    print("outputs: " + ", ".join(str(p) for p in paths.values()))
    if any(c.verdict == "ERROR" for c in res.cells):
        return 3
    return 0 if res.passed else 1


if __name__ == "__main__":
    sys.exit(main())
