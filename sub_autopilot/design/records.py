"""Design records: one YAML file per design point (``config/designs/*.yaml``).

A record holds everything the runtime compensator needs and everything needed
to audit it: the design speed, the augmented ``A`` (12x12), ``B`` (12x2),
``C`` (2x12), the gains ``G`` (2x12) and ``H`` (12x2), the parameters
(``mu``, ``q``, ``theta``, ``R``, ``lag_rad_s``), the margins achieved, the
model's provenance and trim, and optional analysis results.  Units are the
thesis's (ft, ft/s, rad, rad/s, s; psi in rad, z in ft); infinite margins are
written as YAML ``.inf`` / ``-.inf``.

A schedule file (e.g. ``default_schedule.yaml``) lists record files relative to
itself under ``records:``.
"""

from __future__ import annotations

import math
import os

import numpy as np
import yaml

from .ltr import Design

__all__ = [
    "FORMAT",
    "RECORD_VERSION",
    "design_to_dict",
    "design_from_dict",
    "save_record",
    "load_record",
    "load_schedule_paths",
    "save_schedule_file",
    "config_dir",
    "default_schedule_path",
]

FORMAT = "sub_autopilot.design_record"
RECORD_VERSION = 1
_UNITS = {
    "states": ["ft/s", "ft/s", "ft/s", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "ft", "rad", "rad"],
    "inputs": ["rad (sternplane lag input)", "rad (rudder lag input)"],
    "outputs": ["rad (psi)", "ft (z)"],
    "time": "s",
}


def _plain(x):
    """numpy -> plain Python for YAML (floats, lists, dicts)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (complex, np.complexfloating)):
        return [float(np.real(x)), float(np.imag(x))]
    return x


def design_to_dict(design: Design) -> dict:
    """Plain-data form of a :class:`~sub_autopilot.design.ltr.Design`."""
    return _plain(
        {
            "format": FORMAT,
            "version": RECORD_VERSION,
            "speed_kt": design.speed_kt,
            "source": design.source,
            "units": _UNITS,
            "params": design.params,
            "margins": design.margins,
            "trim": design.trim,
            "A": design.A,
            "B": design.B,
            "C": design.C,
            "G": design.G,
            "H": design.H,
            "analysis": design.extra,
            **({"feedforward": design.feedforward} if design.feedforward else {}),
        }
    )


def design_from_dict(data: dict, origin: str = "<dict>") -> Design:
    """Rebuild a :class:`Design` from :func:`design_to_dict` output; errors name ``origin``."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(
            f"{origin}: not a design record (format {data.get('format') if isinstance(data, dict) else type(data)!r}, "
            f"expected {FORMAT!r})"
        )
    missing = [k for k in ("speed_kt", "A", "B", "C", "G", "H", "params") if k not in data]
    if missing:
        raise ValueError(f"{origin}: design record lacks {missing}")
    try:
        design = Design(
            speed_kt=float(data["speed_kt"]),
            A=data["A"],
            B=data["B"],
            C=data["C"],
            G=data["G"],
            H=data["H"],
            params=dict(data["params"]),
            margins=dict(data.get("margins") or {}),
            source=str(data.get("source", "")),
            trim=dict(data.get("trim") or {}),
            extra=dict(data.get("analysis") or {}),
            feedforward=dict(data.get("feedforward") or {}),
        )
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{origin}: {exc}") from exc
    if design.feedforward:
        from .feedforward import check_table  # noqa: PLC0415

        check_table(design.feedforward, f"{origin}: feedforward")
    wi = design.params.get("integrator_rad_s", 0.0)
    try:
        wi = float(wi or 0.0)
    except (TypeError, ValueError):
        raise ValueError(f"{origin}: params.integrator_rad_s must be a number, got {wi!r}") from None
    if not (math.isfinite(wi) and wi >= 0.0):
        raise ValueError(f"{origin}: params.integrator_rad_s must be finite and >= 0, got {wi!r}")
    if wi and design.n_states != 14:
        raise ValueError(f"{origin}: a design with integral action has 14 states, got {design.n_states}")
    for name in ("A", "B", "C", "G", "H"):
        m = getattr(design, name)
        if not np.all(np.isfinite(m)):
            raise ValueError(f"{origin}: {name} has non-finite entries")
    if not math.isfinite(design.speed_kt) or design.speed_kt <= 0:
        raise ValueError(f"{origin}: speed_kt must be positive, got {design.speed_kt!r}")
    return design


def save_record(design: Design, path) -> str:
    """Write ``design`` as a YAML record at ``path`` (directories created); returns the path."""
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(
            f"# LQG/LTR design record at {design.speed_kt:g} kt, written by sub-design "
            "(sub_autopilot.design.records). Thesis units: ft, ft/s, rad, rad/s, s.\n"
        )
        yaml.safe_dump(design_to_dict(design), fh, sort_keys=False, default_flow_style=None, width=200)
    return path


def load_record(path) -> Design:
    """Read a YAML design record written by :func:`save_record`."""
    path = os.fspath(path)
    with open(path, "r", encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    return design_from_dict(data, origin=path)


def config_dir() -> str:
    """Directory of the shipped design records.

    ``$SUB_DESIGNS_DIR`` if set, else ``config/designs`` as the project's one data lookup
    finds it (:func:`sub_sim.config_data.config_dir`: source tree, installed share/, ament
    prefixes).
    """
    env = os.environ.get("SUB_DESIGNS_DIR")
    if env:
        return env
    from sub_sim.config_data import ConfigNotFound, config_candidates  # noqa: PLC0415
    from sub_sim.config_data import config_dir as shipped  # noqa: PLC0415

    try:
        return str(shipped("designs"))
    except ConfigNotFound:
        return str(config_candidates()[0] / "designs")


def default_schedule_path() -> str:
    """Path of ``default_schedule.yaml``, the list of records the controller loads by default."""
    return os.path.join(config_dir(), "default_schedule.yaml")


def is_schedule_file(path) -> bool:
    """True if ``path`` is a schedule file (a mapping with a ``records:`` key), False for a design record."""
    path = os.fspath(path)
    with open(path, "r", encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    return isinstance(data, dict) and "records" in data


def resolve_design_path(name) -> str:
    """A design record or schedule file: ``name`` as given if it exists, else in ``config/designs``."""
    p = os.fspath(name)
    if os.path.exists(p):
        return p
    alt = os.path.join(config_dir(), p)
    if os.path.exists(alt):
        return alt
    raise FileNotFoundError(f"design or schedule file {p!r} not found (nor in {config_dir()})")


def load_schedule_paths(path) -> list:
    """Record paths listed in a schedule file (``records: [file, ...]``, relative to the file)."""
    path = os.fspath(path)
    with open(path, "r", encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict) or not isinstance(data.get("records"), list) or not data["records"]:
        raise ValueError(f"{path}: a schedule file needs a non-empty 'records:' list")
    base = os.path.dirname(os.path.abspath(path))
    return [r if os.path.isabs(r) else os.path.join(base, r) for r in data["records"]]


def save_schedule_file(path, record_paths, description="") -> str:
    """Write a schedule file listing ``record_paths`` (stored relative to the file)."""
    path = os.fspath(path)
    base = os.path.dirname(os.path.abspath(path))
    rel = [os.path.relpath(os.path.abspath(p), base) for p in record_paths]
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump({"description": description, "records": rel}, fh, sort_keys=False)
    return path
