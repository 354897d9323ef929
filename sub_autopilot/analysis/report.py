"""Reports of an analysed run: Markdown, JSON and a PNG of the time histories.

The plot has the panels of the thesis's Figure 4.13 (psi, z, heading error,
depth error, control action against time) in degrees and feet, with the commands
on an axis of their own, the +-10 % settle bands, specification and settling
times, and the thesis's values on the thesis's cases (:func:`run_figure`).
matplotlib runs with the Agg backend (no display needed).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from sub_sim.units import m_to_ft

from .metrics import SURFACES, reference_series

__all__ = ["plot_run", "run_figure", "markdown_report", "json_report", "write_report", "to_jsonable", "verdict"]


def to_jsonable(x):
    """Convert numpy scalars/arrays, dataclasses-as-dicts and non-finite floats for JSON.

    Non-finite floats become ``None`` (JSON has no inf/NaN).
    """
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else None
    if hasattr(x, "as_dict"):
        return to_jsonable(x.as_dict())
    if hasattr(x, "__dict__") and not isinstance(x, type):
        return to_jsonable(vars(x))
    return x


def verdict(results, allow_incomplete=False):
    """``"FAIL"`` when a criterion failed; else ``"INCOMPLETE"`` when one is ``undecided`` (the
    bag is incomplete: :func:`~sub_autopilot.analysis.criteria.mark_incomplete`) unless
    ``allow_incomplete``; else ``"PASS"`` (skips and warnings do not fail; an undecided
    criterion is never counted as a pass)."""
    if any(r.status == "fail" for r in results):
        return "FAIL"
    if not allow_incomplete and any(r.status == "undecided" for r in results):
        return "INCOMPLETE"
    return "PASS"


def _fmt(v, nd=2):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.{nd}f}" if math.isfinite(float(v)) else str(v)
    return str(v)


def _thesis_marks(run):
    """The thesis's values for this run's case (its scenario and speed, nonlinear-model
    entries of ``config/criteria/thesis_figures.yaml``) as plot marks
    ``(panel, t, y, yerr, label)`` in report units (deg, ft), times from the run's start:
    a settling time at the target, a value at its time, an error at a time as a bar of
    +- that error around the target (the thesis gives no sign), a deflection change."""
    from .thesis_figures import _first_window, load_thesis_figures

    meta = run.meta or {}
    scen, speed = meta.get("scenario"), meta.get("speed_kt")
    if not scen or speed is None:
        return []
    try:
        entries = load_thesis_figures()["entries"]
    except (OSError, ValueError, KeyError):
        return []
    t = np.asarray(run.t, float)
    marks = []
    for e in entries:
        if (
            e.get("scenario") != scen
            or e.get("model", "nonlinear") == "linear"
            or not math.isclose(float(e.get("speed_kt", -1)), float(speed), abs_tol=0.01)
        ):
            continue
        label = f"thesis {e.get('section', '')}, {e.get('gains', '')} gains"
        for f in e.get("figures", []):
            kind, q, v = f.get("kind"), f.get("quantity"), float(f.get("value", 0.0))
            if q == "max_deflection" and t.size and "at_s" in f:
                i = SURFACES.index(f["surface"])
                d = np.degrees(np.asarray(run.surfaces, float).reshape(-1, 3)[:, i])
                ta = float(f["at_s"])
                sign = math.copysign(1.0, float(np.interp(ta, t, d)) - d[0] or 1.0)
                marks.append(("surfaces", ta, d[0] + sign * v, 0.0, label))
                continue
            w = _first_window(run, kind) if kind in ("heading", "depth") else None
            if w is None:
                continue
            change = w["target"] - w["y0"]
            sign = math.copysign(1.0, change or 1.0)
            if q == "settle_s":
                marks.append((kind, w["t0"] + v, w["target"], 0.0, label))
            elif q == "value_at":
                marks.append((kind, w["t0"] + float(f["at_s"]), w["y0"] + sign * v, 0.0, label))
            elif q in ("error_pct_at", "error_at"):
                err = v if q == "error_at" else v / 100.0 * abs(change)
                marks.append((kind, w["t0"] + float(f["at_s"]), w["target"], err, label))
    return marks


def plot_run(run, path, title=None, metrics=None):
    """Write :func:`run_figure` as a PNG; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = run_figure(run, title=title, metrics=metrics)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


def run_figure(run, title=None, metrics=None):
    """The figure (matplotlib, Agg) of psi, z, their errors, the surfaces and the commands against time.

    The panels of the thesis's Figure 4.13 in degrees and feet, every axis labelled with its
    unit.  On heading and depth: the reference (recorded, or rebuilt from the orders)
    dashed, for each step or ramp order the +-10 % band around its target that defines the
    settling time (shaded), the specification time (dash-dot, Table 3.2 at the order's
    speed) and the measured settling time (dotted); where the run is one of the thesis's
    cases (its scenario and speed in ``config/criteria/thesis_figures.yaml``), the thesis's
    values as black crosses (:func:`_thesis_marks`; errors as bars around the target).  The actual deflections have their own panel; the commands
    (the input of the 0.1 rad/s lag, far larger than the deflections it produces, e.g.
    212 deg) are on a panel of their own, so neither is cut.
    ``metrics``: :func:`~sub_autopilot.analysis.metrics.run_metrics` of the run (computed
    when not given).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .metrics import run_metrics

    t = np.asarray(run.t, float)
    psi = np.degrees(np.asarray(run.heading, float))
    z = m_to_ft(np.asarray(run.depth, float))
    d = np.degrees(np.asarray(run.surfaces, float).reshape(-1, 3))
    cmd = np.degrees(np.asarray(run.commands, float).reshape(-1, 3))
    has_cmd = cmd.shape[0] > 0 and cmd.shape[0] == np.size(run.commands_t)
    fig, ax = plt.subplots(6 if has_cmd else 5, 1, figsize=(8.0, 13.0 if has_cmd else 11.0), sharex=True)
    panels = {"heading": ax[0], "depth": ax[1]}
    for kind, y, unit in (("heading", psi, "deg"), ("depth", z, "ft")):
        a = panels[kind]
        a.plot(t, y, label="psi" if kind == "heading" else "z")
        a.plot(t, reference_series(run, kind), "--", label="reference")
    ax[0].set_ylabel("heading psi (deg)")
    ax[1].set_ylabel("depth z (ft, down)")
    if metrics is None:
        metrics = run_metrics(run)
    labelled = set()

    def once(name):
        if name in labelled:
            return None
        labelled.add(name)
        return name

    for rec in metrics.get("orders") or []:
        a = panels.get(rec.get("kind"))
        change = rec.get("change") or 0.0
        if a is None or rec.get("shape") not in ("step", "ramp") or not change:
            continue
        t0, target, band = float(rec["t_s"]), float(rec["target"]), 0.1 * abs(float(change))
        a.fill_between(
            [float(rec.get("ramp_end_s", t0)), float(rec.get("end_s", t[-1]))],
            target - band,
            target + band,
            color="tab:green",
            alpha=0.12,
            linewidth=0,
            label=once("+-10 % settle band"),
        )
        if rec.get("spec_time_s") is not None:
            a.axvline(
                t0 + float(rec["spec_time_s"]),
                color="tab:red",
                linestyle="-.",
                linewidth=1.0,
                label=once("spec time (Table 3.2)"),
            )
        if rec.get("settle_s") is not None:
            a.axvline(
                t0 + float(rec["settle_s"]), color="tab:green", linestyle=":", linewidth=1.2, label=once("settled")
            )
    panels["surfaces"] = ax[4]
    for kind, tm, ym, err, label in _thesis_marks(run):
        panels[kind].errorbar(
            [tm],
            [ym],
            yerr=[err] if err else None,
            fmt="kx",
            markersize=8,
            markeredgewidth=2,
            capsize=4,
            label=once(label),
        )
    ax[1].invert_yaxis()
    psi_ref, z_ref = reference_series(run, "heading"), reference_series(run, "depth")
    ax[2].plot(t, psi_ref - psi)
    ax[2].set_ylabel("heading error (deg)")
    ax[3].plot(t, z_ref - z)
    ax[3].set_ylabel("depth error (ft)")
    for i, s in enumerate(SURFACES):
        if d.shape[0] and (s != "fairwater" or np.any(d[:, i] != 0)):
            (line,) = ax[4].plot(t, d[:, i], label=s)
            if has_cmd:
                ax[5].plot(
                    np.asarray(run.commands_t, float),
                    cmd[:, i],
                    color=line.get_color(),
                    linewidth=0.9,
                    label=f"{s} command",
                )
    ax[4].set_ylabel("deflection, actual (deg)")
    if has_cmd:
        ax[5].set_ylabel("command = lag input (deg)")
        ax[5].legend(loc="best", fontsize=8)
    ax[-1].set_xlabel("time (s)")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].legend(loc="best", fontsize=7)
    ax[1].legend(loc="best", fontsize=7)
    ax[4].legend(loc="best", fontsize=8)
    meta = run.meta or {}
    fig.suptitle(
        title
        or f"{meta.get('scenario', 'run')} at "
        f"{_fmt(meta.get('speed_kt'), 1)} kt ({Path(str(meta.get('source', ''))).name})"
    )
    fig.tight_layout()
    return fig


_ORDER_COLS = [
    ("kind", "order"),
    ("shape", "shape"),
    ("t_s", "t (s)"),
    ("change", "change"),
    ("unit", "unit"),
    ("speed_kt", "speed (kt)"),
    ("settle_s", "settle (s)"),
    ("spec_time_s", "spec (s)"),
    ("settle_after_ramp_s", "after ramp (s)"),
    ("overshoot", "overshoot"),
    ("error_pct_spec", "err @spec (%)"),
    ("error_pct_end", "err end (%)"),
    ("iae", "IAE"),
    ("depth_excursion_ft", "depth exc. (ft)"),
    ("heading_deviation_deg", "hdg dev. (deg)"),
]

#: Second order table: the large-order figures (issue 10).
_ORDER_COLS_2 = [
    ("kind", "order"),
    ("target", "target"),
    ("target_from", "direction from"),
    ("error_end", "end error"),
    ("mean_rate_10_90", "mean rate 10-90 (/s)"),
    ("reference_time_s", "ref. reached (s)"),
    ("settle_after_reference_s", "settle after ref. (s)"),
    ("settle_deadline_s", "deadline (s)"),
    ("settle_margin_s", "margin (s)"),
    ("max_pitch_deg", "max pitch (deg)"),
    ("max_depth_rate_ft_s", "max depth rate (ft/s)"),
]


def markdown_report(run, metrics, results, criteria_name="", allow_incomplete=False):
    """Markdown text: run, verdict, criteria, orders, surfaces, warnings."""
    meta = run.meta or {}
    judged = meta.get("completeness", "-")
    if allow_incomplete and not meta.get("complete", True):
        judged += " (allowed: --allow-incomplete; judged on what the bag holds)"
    lines = [f"# Run analysis: {Path(str(meta.get('source', 'run'))).name}", ""]
    lines += [
        f"- scenario: {meta.get('scenario', '-')}",
        f"- speed: {_fmt(metrics.get('speed_kt'), 2)} kt",
        f"- git revision: {meta.get('git_revision', '-')}",
        f"- duration: {_fmt(metrics.get('duration_s'), 1)} s",
        f"- truth from: {meta.get('truth_topic', '-')}",
        f"- orders from: {meta.get('orders_from', '-')}",
        f"- bag: {judged}",
        f"- criteria: {criteria_name or '-'}",
        f"- **verdict: {verdict(results, allow_incomplete)}** "
        f"({sum(r.status == 'pass' for r in results)} pass, "
        f"{sum(r.status == 'fail' for r in results)} fail, "
        f"{sum(r.status == 'warn' for r in results)} warn, "
        f"{sum(r.status == 'undecided' for r in results)} undecided, "
        f"{sum(r.status == 'skip' for r in results)} skipped)",
        "",
    ]
    warns = list(meta.get("warnings", []))
    if warns:
        lines += ["## Warnings", ""] + [f"- {w}" for w in warns] + [""]
    lines += [
        "## Criteria",
        "",
        "| criterion | order | value | limit | result | source | note |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        who = "run" if r.order_index is None else f"#{r.order_index + 1} {r.kind}"
        lines.append(f"| {r.id} | {who} | {_fmt(r.value)} | {r.limit} | {r.status.upper()} | {r.source} | {r.note} |")
    lines += [
        "",
        "## Orders",
        "",
        "| # | " + " | ".join(c for _, c in _ORDER_COLS) + " |",
        "|" + "---|" * (len(_ORDER_COLS) + 1),
    ]
    for i, o in enumerate(metrics.get("orders", [])):
        lines.append(f"| {i + 1} | " + " | ".join(_fmt(o.get(k)) for k, _ in _ORDER_COLS) + " |")
    lines += ["", "| # | " + " | ".join(c for _, c in _ORDER_COLS_2) + " |", "|" + "---|" * (len(_ORDER_COLS_2) + 1)]
    for i, o in enumerate(metrics.get("orders", [])):
        lines.append(f"| {i + 1} | " + " | ".join(_fmt(o.get(k)) for k, _ in _ORDER_COLS_2) + " |")
    lines += [
        "",
        "## Surfaces",
        "",
        "| surface | max (deg) | at (s) | max change from trim (deg) | "
        "max rate (deg/s) | at travel limit (s) | at rate limit (s) | max command (deg) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in SURFACES:
        lines.append(
            f"| {s} | {_fmt(metrics.get(f'max_{s}_deg'))} | "
            f"{_fmt(metrics.get(f'max_{s}_t_s'), 1)} | "
            f"{_fmt(metrics.get(f'max_{s}_change_deg'))} | "
            f"{_fmt(metrics.get(f'max_{s}_rate_deg_s'))} | "
            f"{_fmt(metrics.get(f'{s}_at_travel_limit_s'), 1)} | "
            f"{_fmt(metrics.get(f'{s}_at_rate_limit_s'), 1)} | "
            f"{_fmt(metrics.get(f'max_{s}_command_deg'))} |"
        )
    lim = metrics.get("limits", {})
    lines += [
        "",
        f"Limits used: rate {_fmt(lim.get('rate_deg_s'), 1)} deg/s, travel "
        f"{lim.get('travel_deg')} deg (sternplane, fairwater, rudder).",
        "",
    ]
    modes = meta.get("status_modes_s") or {}
    if modes:
        lines += ["## Controller", "", "Time per mode: " + ", ".join(f"{k} {v:.1f} s" for k, v in modes.items()), ""]
        if meta.get("faults"):
            lines += ["Faults reported: " + "; ".join(meta["faults"]), ""]
    if meta.get("rejected_orders"):
        lines += [f"Invalid orders on the topics (ignored): {len(meta['rejected_orders'])}", ""]
    lines += ["## Headline metrics", "", "| metric | value |", "|---|---|"]
    for k, v in metrics.items():
        if k in ("orders", "limits") or k.startswith("max_fairwater"):
            continue
        lines.append(f"| {k} | {_fmt(v, 3)} |")
    return "\n".join(lines) + "\n"


def json_report(run, metrics, results, criteria_name="", allow_incomplete=False):
    """Dict for the JSON report (``verdict``, ``complete``, ``metrics``, ``criteria``, ``meta``)."""
    meta = {k: v for k, v in (run.meta or {}).items()}
    return to_jsonable(
        {
            "bag": meta.get("source"),
            "verdict": verdict(results, allow_incomplete),
            "complete": meta.get("complete", True),
            "completeness": meta.get("completeness"),
            "allow_incomplete": bool(allow_incomplete),
            "criteria_file": criteria_name,
            "metrics": metrics,
            "criteria": [r.as_dict() for r in results],
            "meta": meta,
        }
    )


def write_report(run, metrics, results, out_dir, stem=None, criteria_name="", plot=True, allow_incomplete=False):
    """Write ``<stem>.md``, ``<stem>.json`` and ``<stem>.png`` into ``out_dir``.

    Returns a dict of the paths written (``markdown``, ``json``, ``plot``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = stem or Path(str((run.meta or {}).get("source", "run"))).stem or "run"
    paths = {"markdown": out / f"{stem}.md", "json": out / f"{stem}.json"}
    paths["markdown"].write_text(
        markdown_report(run, metrics, results, criteria_name, allow_incomplete), encoding="utf-8"
    )
    paths["json"].write_text(
        json.dumps(json_report(run, metrics, results, criteria_name, allow_incomplete), indent=2), encoding="utf-8"
    )
    if plot:
        paths["plot"] = plot_run(run, out / f"{stem}.png", metrics=metrics)
    return paths
