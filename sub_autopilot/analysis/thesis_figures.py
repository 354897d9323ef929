"""The thesis's reported time-domain figures, and our values next to them.

``config/criteria/thesis_figures.yaml`` lists every figure Milliken (1984)
reports for the compensated vehicle (sections 4.7.4, 4.7.5, 5.2.2, 5.2.3,
5.5.1) with its section, speed, scenario and gains.  :func:`our_value`
computes the same quantity from a :class:`~sub_autopilot.analysis.run.Run`, and
:func:`side_by_side` builds the comparison rows for runs keyed by
``(scenario, speed_kt)``.

Units: s for times, deg for heading and deflections, ft for depth, % of the
ordered change for ``*_pct`` quantities.  Times ``at_s`` count from the order.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from .criteria import _config_candidates
from .metrics import SURFACES, channel_series, order_metrics, order_windows

__all__ = [
    "load_thesis_figures",
    "our_value",
    "side_by_side",
    "side_by_side_markdown",
    "thesis_gains_cases",
    "QUANTITY_UNITS",
]

FORMAT = "sub_autopilot.thesis_figures/1"

#: Unit of each quantity (``None``: deg for heading, ft for depth).
QUANTITY_UNITS = {
    "settle_s": "s",
    "error_pct_at": "%",
    "error_at": None,
    "value_at": None,
    "max_deflection": "deg",
    "overshoot": None,
    "overshoot_pct": "%",
    "within_after_ramp_s": "s",
    "reached_after_ramp_s": "s",
    "max_depth_excursion": "ft",
    "depth_excursion_at": "ft",
    "max_heading_deviation": "deg",
}


def figures_path():
    """Path of ``config/criteria/thesis_figures.yaml``."""
    for p in _config_candidates("criteria/thesis_figures.yaml"):
        if p.is_file():
            return p
    raise FileNotFoundError("config/criteria/thesis_figures.yaml not found")


@lru_cache(maxsize=4)
def _load(path):
    doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"{path}: not a thesis figures file (format must be {FORMAT!r})")
    for e in doc.get("entries", []):
        for f in e.get("figures", []):
            if f.get("quantity") not in QUANTITY_UNITS:
                raise ValueError(f"{path}: entry {e.get('id')}: unknown quantity {f.get('quantity')!r}")
    return doc


def load_thesis_figures(path=None):
    """The parsed figures file (dict with ``entries`` and ``speed_ranges``)."""
    return _load(str(path or figures_path()))


def _unit(fig):
    u = QUANTITY_UNITS[fig["quantity"]]
    if u is not None:
        return u
    return "deg" if fig.get("kind") == "heading" else "ft"


def _first_window(run, kind):
    ws = [w for w in order_windows(run) if w["order"].kind == kind]
    return ws[0] if ws else None


def _held(run, w, other):
    """Value the other channel is held at during order window ``w`` (report units)."""
    t = np.asarray(run.t, float)
    prev = [v for v in order_windows(run) if v["order"].kind == other and v["t0"] < w["t0"]]
    return prev[-1]["target"] if prev else float(np.interp(w["t0"], t, channel_series(run, other)))


def our_value(run, fig):
    """Our value of one thesis figure (a dict of the figures file) from ``run``; None if n/a.

    See the header of ``thesis_figures.yaml`` for each quantity's definition.
    """
    q = fig["quantity"]
    t = np.asarray(run.t, float)
    if q == "max_deflection":
        i = SURFACES.index(fig["surface"])
        d = np.degrees(np.asarray(run.surfaces, float).reshape(-1, 3)[:, i])
        return float(np.max(np.abs(d - d[0]))) if d.size else None
    kind = fig.get("kind")
    w = _first_window(run, kind)
    if w is None or t.size == 0:
        return None
    y = channel_series(run, kind)
    m = (t >= w["t0"]) & (t <= w["t_end"])
    tw, yw = t[m], y[m]
    change = w["target"] - w["y0"]
    if "at_s" in fig and q not in ("max_deflection",):
        ta = w["t0"] + float(fig["at_s"])
        if tw.size == 0 or ta > tw[-1] + 1e-6:
            return None  # the run is shorter than the thesis's
        ya = float(np.interp(ta, tw, yw))
    if q in ("settle_s", "overshoot", "overshoot_pct"):
        rec = [r for r in order_metrics(run) if r["kind"] == kind][0]
        return rec[{"settle_s": "settle_s", "overshoot": "overshoot", "overshoot_pct": "overshoot_pct"}[q]]
    if q == "error_pct_at":
        return abs(w["target"] - ya) / abs(change) * 100.0 if change else None
    if q == "error_at":
        return abs(w["target"] - ya)
    if q == "value_at":
        return (ya - w["y0"]) * math.copysign(1.0, change) if change else ya - w["y0"]
    if q == "within_after_ramp_s":
        band = float(fig.get("band", 0.1 * abs(change)))
        k = np.nonzero((tw >= w["ramp_end"]) & (np.abs(w["target"] - yw) <= band))[0]
        return float(tw[k[0]] - w["ramp_end"]) if k.size else None
    if q == "reached_after_ramp_s":
        k = np.nonzero((w["target"] - yw) * math.copysign(1.0, change) <= 0)[0]
        return float(max(0.0, tw[k[0]] - w["ramp_end"])) if k.size else None
    if q in ("max_depth_excursion", "depth_excursion_at", "max_heading_deviation"):
        other = "depth" if kind == "heading" else "heading"
        hold = _held(run, w, other)
        yo = channel_series(run, other)
        if q == "depth_excursion_at":
            return abs(float(np.interp(w["t0"] + float(fig["at_s"]), t, yo)) - hold)
        return float(np.max(np.abs(yo[m] - hold))) if m.any() else None
    raise ValueError(f"unknown quantity {q!r}")


def thesis_gains_cases(path=None):
    """The nonlinear cases of the figures file with the thesis's own gains.

    Returns
    -------
    list of (scenario, speed_kt, gains_label, [schedule file paths])
        One per distinct (scenario, speed, gains) of the entries; the files are
        ``config/designs/<file>`` as listed under ``gains_files``.
    """
    doc = load_thesis_figures(path)
    files = doc.get("gains_files") or {}
    designs = figures_path().parents[1] / "designs"
    out, seen = [], set()
    for e in doc["entries"]:
        if e.get("model", "nonlinear") != "nonlinear" or e["gains"] not in files:
            continue
        key = (e["scenario"], float(e["speed_kt"]), e["gains"])
        if key not in seen:
            seen.add(key)
            out.append(key + ([str(designs / f) for f in files[e["gains"]]],))
    return out


def side_by_side(runs, path=None, models=("nonlinear",), thesis_gain_runs=None):
    """Comparison rows for every thesis figure that has a run.

    Parameters
    ----------
    runs : dict
        ``{(scenario, speed_kt): Run}`` (speed as a number; matched within 0.01 kt).
    models : tuple of str
        Which thesis simulations to compare with (``nonlinear``, ``linear``).
    thesis_gain_runs : dict, optional
        ``{(scenario, speed_kt, gains_label): Run}``: the same cases run with the thesis's
        own gains (:func:`thesis_gains_cases`); their values go in ``ours_thesis_gains``.

    Returns
    -------
    list of dict
        ``id, section, figure, speed_kt, scenario, gains, model, quantity, what, at_s,
        unit, thesis, ours, note`` (``ours`` None when the run is missing or too short).
    """
    doc = load_thesis_figures(path)
    rows = []
    for e in doc["entries"]:
        if e.get("model", "nonlinear") not in models:
            continue
        run = None
        for (sc, sp), r in runs.items():
            if sc == e["scenario"] and abs(float(sp) - float(e["speed_kt"])) < 0.01:
                run = r
        run_tg = None
        for (sc, sp, g), r in (thesis_gain_runs or {}).items():
            if sc == e["scenario"] and abs(float(sp) - float(e["speed_kt"])) < 0.01 and g == e["gains"]:
                run_tg = r
        for f in e["figures"]:
            ours = our_value(run, f) if run is not None else None
            ours_tg = our_value(run_tg, f) if run_tg is not None else None
            rows.append(
                dict(
                    id=e["id"],
                    section=e["section"],
                    figure=e.get("figure", ""),
                    speed_kt=e["speed_kt"],
                    scenario=e["scenario"],
                    gains=e["gains"],
                    model=e.get("model", "nonlinear"),
                    quantity=f["quantity"],
                    what=f.get("kind") or f.get("surface"),
                    at_s=f.get("at_s"),
                    unit=_unit(f),
                    thesis=f["value"],
                    ours=ours,
                    ours_thesis_gains=ours_tg,
                    note=_note(f, run, ours),
                )
            )
    return rows


def _note(fig, run, ours):
    n = fig.get("note", "")
    if run is None:
        n += " (no run)"
    elif ours is None:
        n += " (not reached / not available in our run)"
    return n.strip()


def _f(v):
    if v is None:
        return "-"
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def side_by_side_markdown(rows):
    """Markdown table of :func:`side_by_side` rows."""
    tg = any(r.get("ours_thesis_gains") is not None for r in rows)
    out = [
        "| section | fig. | speed (kt) | scenario | thesis gains | quantity | of | at (s) | "
        "unit | thesis | ours |" + (" ours, thesis gains |" if tg else "") + " note |",
        "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if tg else "") + "---|",
    ]
    for r in rows:
        out.append(
            f"| {r['section']} | {r['figure']} | {r['speed_kt']} | {r['scenario']} | "
            f"{r['gains']} | {r['quantity']} | {r['what'] or ''} | "
            f"{'' if r['at_s'] is None else r['at_s']} | {r['unit']} | "
            f"{_f(r['thesis'])} | {_f(r['ours'])} |"
            + (f" {_f(r.get('ours_thesis_gains'))} |" if tg else "")
            + f" {r['note']} |"
        )
    return "\n".join(out) + "\n"
