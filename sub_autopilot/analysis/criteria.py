"""Criteria files: pass/fail limits on a run's metrics, and checking a run against them.

A criteria file (YAML, format ``sub_autopilot.criteria/1``) holds speed tables and
a list of criteria; the default, ``config/criteria/thesis.yaml``, is the
time-domain specification of Milliken (1984) chapter 3.  See docs/analysis.md
for the format.  In short::

    include_tables: [thesis.yaml]               # optional: the tables of these files (paths
                                                # relative to this one), not their criteria
    tables:
      settle_time_s: {interpolation: linear, speed_kt: [5, 10, 20, 30], value: [400, 300, 200, 100]}
      depth_excursion_ft: {interpolation: bands, bands: [{below_kt: 10, value: 10}, ...]}
    criteria:
      - id: heading_settle
        order: {kind: heading, shape: step}     # per order; omit for a run-level metric;
                                                # a list matches any of its values:
                                                # {kind: heading, shape: [step, ramp]}
        metric: settle_s                        # key of the per-order record / run metrics
        max: {table: settle_time_s}             # or a number; also min, max_abs
        if_missing: fail                        # None value: fail or skip (default skip)
        severity: fail                          # fail (default) or warn: reported, verdict unchanged
        source: "Table 3.2"

Speed-dependent limits are evaluated at the speed of the order (``speed_kt`` of
the per-order record) or, for run-level criteria, the run's speed.  Outside the
table's speed range the limit is clamped to the end rows (stated in the result).

A table name defined twice (in the file and in an included one, or in two
included files) is an error: one name, one definition.

A value that is None is never a pass: ``if_missing: fail`` (use it where a
missing value means the run did not do it, e.g. never settled, never reached
90 % of the change, no pitch recorded) makes it a failure with a note saying
why; ``skip`` is for a criterion that does not apply (e.g. the depth excursion
"during a course change" when a depth change was ordered too).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

__all__ = [
    "Criteria",
    "CriteriaError",
    "CheckResult",
    "load_criteria",
    "default_criteria_path",
    "criteria_path",
    "thesis_settle_time_s",
    "thesis_depth_excursion_ft",
    "large_order_min_rate",
    "MIN_RATE_TABLES",
    "check",
    "mark_incomplete",
    "MONOTONE_METRICS",
]

FORMAT = "sub_autopilot.criteria/1"


class CriteriaError(ValueError):
    """A criteria file that cannot be used (the message names the file and the entry)."""


def _config_candidates(rel):
    """``<root>/<rel>`` for each root of the project's one data lookup (sub_sim.config_data)."""
    from sub_sim.config_data import config_candidates  # noqa: PLC0415

    for root in config_candidates():
        yield root / rel


def criteria_path(name):
    """Path of the shipped criteria file ``config/criteria/<name>`` (source tree, then
    installed share/)."""
    for p in _config_candidates(f"criteria/{name}"):
        if p.is_file():
            return p
    raise CriteriaError(
        f"config/criteria/{name} not found in the source tree, "
        f"{sys.prefix}/share/sub_autopilot/config or AMENT_PREFIX_PATH"
    )


def default_criteria_path():
    """Path of ``config/criteria/thesis.yaml`` (source tree, then installed share/)."""
    return criteria_path("thesis.yaml")


@dataclass
class Table:
    """A speed table: ``linear`` (interpolated, clamped) or ``bands``."""

    name: str
    interpolation: str
    speed_kt: list = field(default_factory=list)
    value: list = field(default_factory=list)
    bands: list = field(default_factory=list)
    source: str = ""

    def __call__(self, speed_kt):
        """Limit at ``speed_kt`` (kt)."""
        v = float(speed_kt)
        if not math.isfinite(v):
            raise ValueError(f"speed {speed_kt!r} kt is not finite")
        if self.interpolation == "linear":
            return float(np.interp(v, self.speed_kt, self.value))
        for b in self.bands:
            if "below_kt" in b and v < float(b["below_kt"]):
                return float(b["value"])
            if "upto_kt" in b and v <= float(b["upto_kt"]):
                return float(b["value"])
            if "below_kt" not in b and "upto_kt" not in b:
                return float(b["value"])
        raise ValueError(f"table {self.name}: no band for {v} kt")

    def clamped(self, speed_kt):
        """True when ``speed_kt`` lies outside a linear table's speed range."""
        return self.interpolation == "linear" and not (min(self.speed_kt) <= speed_kt <= max(self.speed_kt))


@dataclass
class Criterion:
    """One limit on one metric (see the module docstring)."""

    id: str
    metric: str
    order: dict | None = None
    max: object = None
    min: object = None
    max_abs: object = None
    if_missing: str = "skip"
    severity: str = "fail"
    description: str = ""
    source: str = ""


@dataclass
class Criteria:
    """A loaded criteria file."""

    name: str
    path: str
    tables: dict
    criteria: list
    description: str = ""

    def limit(self, spec, speed_kt):
        """Evaluate a limit spec (number or ``{table: NAME}``) at ``speed_kt``."""
        if spec is None:
            return None
        if isinstance(spec, dict):
            return self.tables[spec["table"]](speed_kt)
        return float(spec)


def _parse_table(name, d, path):
    if not isinstance(d, dict):
        raise CriteriaError(f"{path}: table {name!r} must be a mapping")
    interp = d.get("interpolation", "linear")
    if interp == "linear":
        s, v = d.get("speed_kt"), d.get("value")
        if not s or not v or len(s) != len(v) or list(s) != sorted(s):
            raise CriteriaError(f"{path}: table {name!r} needs increasing speed_kt and value lists of the same length")
        return Table(name, interp, [float(x) for x in s], [float(x) for x in v], source=d.get("source", ""))
    if interp == "bands":
        bands = d.get("bands")
        if not bands or any("value" not in b for b in bands):
            raise CriteriaError(f"{path}: table {name!r} needs bands with a value each")
        return Table(name, interp, bands=bands, source=d.get("source", ""))
    raise CriteriaError(f"{path}: table {name!r}: interpolation {interp!r} is not linear or bands")


def _read_doc(p):
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as e:
        raise CriteriaError(f"cannot read criteria file {p}: {e}") from e
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CriteriaError(f"{p}: not a criteria file (format must be {FORMAT!r})")
    return doc


def _load_tables(p, doc, chain):
    """Tables of ``doc`` (file ``p``) and of the files it includes; ``chain``: includers."""
    inc = doc.get("include_tables") or []
    if isinstance(inc, str):
        inc = [inc]
    if not isinstance(inc, list) or not all(isinstance(x, str) for x in inc):
        raise CriteriaError(f"{p}: include_tables must be a file name or a list of them")
    tables = {}
    for name in inc:
        q = (p.parent / name).resolve()
        if q in chain:
            raise CriteriaError(
                f"{p}: include_tables {name!r} includes itself ({' -> '.join(str(c) for c in chain + [q])})"
            )
        for k, tab in _load_tables(q, _read_doc(q), chain + [q]).items():
            if k in tables:
                raise CriteriaError(f"{p}: table {k!r} is defined in two included files")
            tables[k] = tab
    own = doc.get("tables") or {}
    if not isinstance(own, dict):
        raise CriteriaError(f"{p}: tables must be a mapping")
    for k, v in own.items():
        if k in tables:
            raise CriteriaError(
                f"{p}: table {k!r} is also defined in an included file "
                f"({tables[k].source or 'no source'}); define it once"
            )
        tables[k] = _parse_table(k, v, p)
    return tables


def load_criteria(path=None):
    """Load and validate a criteria file (default: the thesis's chapter 3 file).

    Raises
    ------
    CriteriaError
        Unreadable file, wrong format tag, unknown table, a criterion without a limit,
        an ``include_tables`` loop or a table defined twice.
    """
    p = Path(path) if path is not None else default_criteria_path()
    doc = _read_doc(p)
    tables = _load_tables(p, doc, [p.resolve()])
    crits = []
    for i, c in enumerate(doc.get("criteria") or []):
        if not isinstance(c, dict) or "id" not in c or "metric" not in c:
            raise CriteriaError(f"{p}: criterion #{i + 1} needs an id and a metric")
        extra = set(c) - set(Criterion.__dataclass_fields__)
        if extra:
            raise CriteriaError(f"{p}: criterion {c['id']!r}: unknown keys {sorted(extra)}")
        cr = Criterion(**c)
        if cr.max is None and cr.min is None and cr.max_abs is None:
            raise CriteriaError(f"{p}: criterion {cr.id!r} has no max, min or max_abs")
        for spec in (cr.max, cr.min, cr.max_abs):
            if isinstance(spec, dict) and spec.get("table") not in tables:
                raise CriteriaError(f"{p}: criterion {cr.id!r} refers to unknown table {spec.get('table')!r}")
        if cr.order is not None and not isinstance(cr.order, dict):
            raise CriteriaError(f"{p}: criterion {cr.id!r}: order must be a mapping")
        if cr.if_missing not in ("fail", "skip"):
            raise CriteriaError(f"{p}: criterion {cr.id!r}: if_missing must be fail or skip")
        if cr.severity not in ("fail", "warn"):
            raise CriteriaError(f"{p}: criterion {cr.id!r}: severity must be fail or warn")
        crits.append(cr)
    return Criteria(doc.get("name", p.stem), str(p), tables, crits, doc.get("description", ""))


@lru_cache(maxsize=1)
def _thesis():
    return load_criteria(None)


def thesis_settle_time_s(speed_kt):
    """Table 3.2 settling time at ``speed_kt`` (s), linear in speed, clamped to 5..30 kt."""
    return _thesis().tables["settle_time_s"](speed_kt)


def thesis_depth_excursion_ft(speed_kt):
    """Table 3.3 allowable depth excursion during a course change at ``speed_kt`` (ft)."""
    return _thesis().tables["depth_excursion_ft"](speed_kt)


@lru_cache(maxsize=1)
def _large_orders():
    return load_criteria(criteria_path("large_orders.yaml"))


#: Table of ``large_orders.yaml`` holding the smallest acceptable mean rate of each kind.
MIN_RATE_TABLES = {"heading": "min_turn_rate_deg_s", "depth": "min_depth_rate_ft_s"}


def large_order_min_rate(kind, speed_kt):
    """Smallest acceptable mean rate over 10-90 % of a change at ``speed_kt`` (issue 10):
    deg/s for ``kind="heading"``, ft/s for ``"depth"`` (tables of
    ``config/criteria/large_orders.yaml``, linear in speed, clamped)."""
    return _large_orders().tables[MIN_RATE_TABLES[kind]](speed_kt)


@dataclass
class CheckResult:
    """Outcome of one criterion on one order (or on the run)."""

    id: str
    description: str
    metric: str
    value: object
    limit: str
    status: str  # "pass", "fail", "warn" (failed, severity warn), "skip", "undecided" (incomplete bag)
    order_index: int | None = None
    kind: str | None = None
    speed_kt: float | None = None
    source: str = ""
    note: str = ""

    def as_dict(self):
        """Plain dict for JSON."""
        return dict(self.__dict__)


_MISSING_NOTES = {
    "settle_s": "not settled within the order's window",
    "settle_margin_s": "not within 10 % of the change by the end of the order's window",
    "settle_after_reference_s": "not settled, or the reference never reached the target",
    "mean_rate_10_90": "90 % of the change not reached within the order's window",
    "max_pitch_deg": "undecided: the run has no pitch record",
    "overshoot": "no change ordered",
    "error_pct_spec": "the order's window is shorter than the spec time",
    "depth_excursion_ft": "not applicable: a depth order was given in the window",
    "heading_deviation_deg": "not applicable: a heading order was given in the window",
}


def _matches(sel, rec):
    """``rec`` has every value of the selector ``sel`` (a list value: any of its items)."""
    return all((rec.get(k) in v) if isinstance(v, list) else (rec.get(k) == v) for k, v in (sel or {}).items())


def _check_one(cr, crit, value, speed_kt, **where):
    lims = []
    ok = True
    notes = []
    for name, spec, op in (("max", cr.max, "<="), ("min", cr.min, ">="), ("max_abs", cr.max_abs, "abs <=")):
        if spec is None:
            continue
        if isinstance(spec, dict) and speed_kt is None:
            # Undecidable: a failure where a missing value is one (if_missing: fail).
            status = "fail" if cr.if_missing == "fail" else "skip"
            if status == "fail" and cr.severity == "warn":
                status = "warn"
            return CheckResult(
                cr.id,
                cr.description,
                cr.metric,
                value,
                "speed unknown",
                status,
                source=cr.source,
                note="undecided: no speed for a speed table",
                **where,
            )
        lim = crit.limit(spec, speed_kt)
        if isinstance(spec, dict):
            tab = crit.tables[spec["table"]]
            if tab.clamped(speed_kt):
                notes.append(f"{speed_kt:g} kt outside {spec['table']} range, end row used")
        lims.append(f"{op} {lim:g}")
        if value is not None:
            v = float(value)
            if name == "max":
                ok &= v <= lim
            elif name == "min":
                ok &= v >= lim
            else:
                ok &= abs(v) <= lim
    limit = " and ".join(lims)
    if value is None:
        status = "fail" if cr.if_missing == "fail" else "skip"
        notes.append(_MISSING_NOTES.get(cr.metric, "no value"))
    elif not math.isfinite(float(value)):
        status = "fail"
        notes.append("non-finite value")
    else:
        status = "pass" if ok else "fail"
    if status == "fail" and cr.severity == "warn":
        status = "warn"
    return CheckResult(
        cr.id,
        cr.description,
        cr.metric,
        value,
        limit,
        status,
        speed_kt=speed_kt,
        source=cr.source,
        note="; ".join(notes),
        **where,
    )


def check(metrics, criteria=None):
    """Check run metrics (from :func:`~sub_autopilot.analysis.metrics.run_metrics`).

    Parameters
    ----------
    metrics : dict
        ``run_metrics(run)``; per-order criteria use ``metrics['orders']``.
    criteria : Criteria, optional
        Default: the thesis file.

    Returns
    -------
    list of CheckResult
        One per (criterion, matching order); a per-order criterion with no
        matching order gives one ``skip`` result.
    """
    crit = criteria or _thesis()
    out = []
    for cr in crit.criteria:
        if cr.order is not None:
            matched = [(i, r) for i, r in enumerate(metrics.get("orders", [])) if _matches(cr.order, r)]
            if not matched:
                out.append(
                    CheckResult(
                        cr.id, cr.description, cr.metric, None, "", "skip", source=cr.source, note="no matching order"
                    )
                )
            for i, r in matched:
                if cr.metric not in r:
                    raise CriteriaError(
                        f"{crit.path}: criterion {cr.id!r}: per-order metric {cr.metric!r} unknown (known: {sorted(r)})"
                    )
                sp = r.get("speed_kt", metrics.get("speed_kt"))
                out.append(_check_one(cr, crit, r[cr.metric], sp, order_index=i, kind=r.get("kind")))
        else:
            if cr.metric not in metrics:
                raise CriteriaError(f"{crit.path}: criterion {cr.id!r}: run metric {cr.metric!r} unknown")
            out.append(_check_one(cr, crit, metrics[cr.metric], metrics.get("speed_kt")))
    return out


#: Metrics that can only grow with more data (a largest value so far): a limit they already
#: exceed in an incomplete bag is a decided failure.  Every other figure may still change.
MONOTONE_METRICS = frozenset(
    {"overshoot", "depth_excursion_ft", "heading_deviation_deg", "max_pitch_deg", "max_depth_rate_ft_s"}
)


def _monotone(metric):
    return metric in MONOTONE_METRICS or (metric.startswith("max_") and not metric.endswith("_t_s"))


def mark_incomplete(results, metrics, meta):
    """Results of an incomplete bag (``meta['complete']`` False, see analysis.bag): a criterion
    the missing data could still change is ``undecided``, never a pass.

    Per order: every result on an order whose window runs to the end of the data; run level:
    every result.  A failure stays a failure where the metric can only grow
    (:data:`MONOTONE_METRICS`, the run's ``max_*``); a pass, a skip (e.g. a spec time beyond the
    bag's end) or any other failure becomes ``undecided``.  A complete bag: unchanged.
    """
    if meta.get("complete", True):
        return results
    end = float(meta.get("data_end_s", metrics.get("duration_s") or 0.0))
    orders = metrics.get("orders", [])
    why = meta.get("completeness", "incomplete bag")
    for r in results:
        if r.order_index is not None:
            rec = orders[r.order_index] if r.order_index < len(orders) else {}
            end_s = rec.get("end_s")
            if end_s is not None and float(end_s) < end - 1e-6:
                continue  # this order's window ended before the data did: decided
        if r.status in ("fail", "warn") and _monotone(r.metric):
            continue
        if r.status in ("pass", "skip", "fail", "warn"):
            r.note = "; ".join(x for x in (f"undecided ({why})", r.note) if x)
            r.status = "undecided"
    return results
