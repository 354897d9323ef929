"""Reports of an analysed run: Markdown, JSON and a PNG of the time histories.

The plot has the panels of the thesis's Figure 4.13 (psi, z, heading error,
depth error, control action against time) in degrees and feet.  matplotlib
runs with the Agg backend (no display needed).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from sub_sim.units import m_to_ft

from .metrics import SURFACES, reference_series

__all__ = ["plot_run", "markdown_report", "json_report", "write_report", "to_jsonable", "verdict"]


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


def verdict(results):
    """``"PASS"`` when no criterion failed, else ``"FAIL"`` (skips and warnings do not fail)."""
    return "FAIL" if any(r.status == "fail" for r in results) else "PASS"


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


def plot_run(run, path, title=None):
    """Write a PNG of psi, z, their errors and the surfaces against time (Figure 4.13 layout).

    Heading in deg, depth in ft, surfaces in deg; the references (recorded, or
    rebuilt from the orders) are dashed; commands, when recorded, dotted.  The commands are
    the input of the 0.1 rad/s lag, far larger than the deflections it produces, so the
    surface axis is scaled to the actual deflections and the command traces are cut by it.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(run.t, float)
    psi = np.degrees(np.asarray(run.heading, float))
    z = m_to_ft(np.asarray(run.depth, float))
    psi_ref = reference_series(run, "heading")
    z_ref = reference_series(run, "depth")
    fig, ax = plt.subplots(5, 1, figsize=(8.0, 11.0), sharex=True)
    ax[0].plot(t, psi, label="psi")
    ax[0].plot(t, psi_ref, "--", label="reference")
    ax[0].set_ylabel("heading psi (deg)")
    ax[1].plot(t, z, label="z")
    ax[1].plot(t, z_ref, "--", label="reference")
    ax[1].set_ylabel("depth z (ft, down)")
    ax[1].invert_yaxis()
    ax[2].plot(t, psi_ref - psi)
    ax[2].set_ylabel("heading error (deg)")
    ax[3].plot(t, z_ref - z)
    ax[3].set_ylabel("depth error (ft)")
    d = np.degrees(np.asarray(run.surfaces, float).reshape(-1, 3))
    cmd = np.degrees(np.asarray(run.commands, float).reshape(-1, 3))
    for i, s in enumerate(SURFACES):
        if d.shape[0] and (s != "fairwater" or np.any(d[:, i] != 0)):
            line, = ax[4].plot(t, d[:, i], label=s)
            if cmd.shape[0] == np.size(run.commands_t) and cmd.shape[0]:
                ax[4].plot(np.asarray(run.commands_t, float), cmd[:, i], ":",
                           color=line.get_color(), linewidth=0.8)
    if d.shape[0]:
        span = max(1.0, float(np.nanmax(np.abs(d)))) * 1.25
        ax[4].set_ylim(-span, span)
    ax[4].set_ylabel("deflection (deg)\n(dotted: lag input)")
    ax[4].set_xlabel("time (s)")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].legend(loc="best", fontsize=8)
    ax[4].legend(loc="best", fontsize=8)
    meta = run.meta or {}
    fig.suptitle(title or f"{meta.get('scenario', 'run')} at "
                 f"{_fmt(meta.get('speed_kt'), 1)} kt ({Path(str(meta.get('source', ''))).name})")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


_ORDER_COLS = [("kind", "order"), ("shape", "shape"), ("t_s", "t (s)"), ("change", "change"),
               ("unit", "unit"), ("speed_kt", "speed (kt)"), ("settle_s", "settle (s)"),
               ("spec_time_s", "spec (s)"), ("settle_after_ramp_s", "after ramp (s)"),
               ("overshoot", "overshoot"), ("error_pct_spec", "err @spec (%)"),
               ("error_pct_end", "err end (%)"), ("iae", "IAE"),
               ("depth_excursion_ft", "depth exc. (ft)"),
               ("heading_deviation_deg", "hdg dev. (deg)")]

#: Second order table: the large-order figures (issue 10).
_ORDER_COLS_2 = [("kind", "order"), ("target", "target"), ("target_from", "direction from"),
                 ("error_end", "end error"), ("mean_rate_10_90", "mean rate 10-90 (/s)"),
                 ("reference_time_s", "ref. reached (s)"),
                 ("settle_after_reference_s", "settle after ref. (s)"),
                 ("settle_deadline_s", "deadline (s)"), ("settle_margin_s", "margin (s)"),
                 ("max_pitch_deg", "max pitch (deg)"),
                 ("max_depth_rate_ft_s", "max depth rate (ft/s)")]


def markdown_report(run, metrics, results, criteria_name=""):
    """Markdown text: run, verdict, criteria, orders, surfaces, warnings."""
    meta = run.meta or {}
    lines = [f"# Run analysis: {Path(str(meta.get('source', 'run'))).name}", ""]
    lines += [f"- scenario: {meta.get('scenario', '-')}", f"- speed: {_fmt(metrics.get('speed_kt'), 2)} kt",
              f"- git revision: {meta.get('git_revision', '-')}",
              f"- duration: {_fmt(metrics.get('duration_s'), 1)} s",
              f"- truth from: {meta.get('truth_topic', '-')}",
              f"- criteria: {criteria_name or '-'}",
              f"- **verdict: {verdict(results)}** "
              f"({sum(r.status == 'pass' for r in results)} pass, "
              f"{sum(r.status == 'fail' for r in results)} fail, "
              f"{sum(r.status == 'warn' for r in results)} warn, "
              f"{sum(r.status == 'skip' for r in results)} skipped)", ""]
    warns = list(meta.get("warnings", []))
    if warns:
        lines += ["## Warnings", ""] + [f"- {w}" for w in warns] + [""]
    lines += ["## Criteria", "", "| criterion | order | value | limit | result | source | note |",
              "|---|---|---|---|---|---|---|"]
    for r in results:
        who = "run" if r.order_index is None else f"#{r.order_index + 1} {r.kind}"
        lines.append(f"| {r.id} | {who} | {_fmt(r.value)} | {r.limit} | {r.status.upper()} | "
                     f"{r.source} | {r.note} |")
    lines += ["", "## Orders", "", "| # | " + " | ".join(c for _, c in _ORDER_COLS) + " |",
              "|" + "---|" * (len(_ORDER_COLS) + 1)]
    for i, o in enumerate(metrics.get("orders", [])):
        lines.append(f"| {i + 1} | " + " | ".join(_fmt(o.get(k)) for k, _ in _ORDER_COLS) + " |")
    lines += ["", "| # | " + " | ".join(c for _, c in _ORDER_COLS_2) + " |",
              "|" + "---|" * (len(_ORDER_COLS_2) + 1)]
    for i, o in enumerate(metrics.get("orders", [])):
        lines.append(f"| {i + 1} | " + " | ".join(_fmt(o.get(k)) for k, _ in _ORDER_COLS_2)
                     + " |")
    lines += ["", "## Surfaces", "", "| surface | max (deg) | at (s) | max change from trim (deg) | "
              "max rate (deg/s) | at travel limit (s) | at rate limit (s) | max command (deg) |",
              "|---|---|---|---|---|---|---|---|"]
    for s in SURFACES:
        lines.append(f"| {s} | {_fmt(metrics.get(f'max_{s}_deg'))} | "
                     f"{_fmt(metrics.get(f'max_{s}_t_s'), 1)} | "
                     f"{_fmt(metrics.get(f'max_{s}_change_deg'))} | "
                     f"{_fmt(metrics.get(f'max_{s}_rate_deg_s'))} | "
                     f"{_fmt(metrics.get(f'{s}_at_travel_limit_s'), 1)} | "
                     f"{_fmt(metrics.get(f'{s}_at_rate_limit_s'), 1)} | "
                     f"{_fmt(metrics.get(f'max_{s}_command_deg'))} |")
    lim = metrics.get("limits", {})
    lines += ["", f"Limits used: rate {_fmt(lim.get('rate_deg_s'), 1)} deg/s, travel "
              f"{lim.get('travel_deg')} deg (sternplane, fairwater, rudder).", ""]
    modes = meta.get("status_modes_s") or {}
    if modes:
        lines += ["## Controller", "", "Time per mode: " +
                  ", ".join(f"{k} {v:.1f} s" for k, v in modes.items()), ""]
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


def json_report(run, metrics, results, criteria_name=""):
    """Dict for the JSON report (``verdict``, ``metrics``, ``criteria``, ``meta``)."""
    meta = {k: v for k, v in (run.meta or {}).items()}
    return to_jsonable({"bag": meta.get("source"), "verdict": verdict(results),
                        "criteria_file": criteria_name, "metrics": metrics,
                        "criteria": [r.as_dict() for r in results], "meta": meta})


def write_report(run, metrics, results, out_dir, stem=None, criteria_name="", plot=True):
    """Write ``<stem>.md``, ``<stem>.json`` and ``<stem>.png`` into ``out_dir``.

    Returns a dict of the paths written (``markdown``, ``json``, ``plot``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = stem or Path(str((run.meta or {}).get("source", "run"))).stem or "run"
    paths = {"markdown": out / f"{stem}.md", "json": out / f"{stem}.json"}
    paths["markdown"].write_text(markdown_report(run, metrics, results, criteria_name),
                                 encoding="utf-8")
    paths["json"].write_text(json.dumps(json_report(run, metrics, results, criteria_name),
                                        indent=2), encoding="utf-8")
    if plot:
        paths["plot"] = plot_run(run, out / f"{stem}.png")
    return paths
