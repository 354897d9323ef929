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

Validation (:func:`design_from_dict`, :func:`load_record`, :func:`load_schedule_paths`): a
missing or unreadable file, invalid YAML, missing keys, wrong shapes, non-finite entries, a
design speed outside 5-30 kt, and a speed label that does not match the model the record
stores (:func:`check_speed_matches_model`) are each a
:class:`~sub_autopilot.errors.ConfigError` with one line naming the file.
"""

from __future__ import annotations

import math
import os

import numpy as np
import yaml

from sub_sim.config_data import read_yaml
from sub_sim.trim import SPEED_RANGE_KT
from sub_sim.units import kt_to_fps

from ..errors import ConfigError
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
    "check_speed_matches_model",
    "SPEED_MATCH_TOL",
]

#: Largest relative difference between a record's ``speed_kt`` and the forward speed of the
#: model it stores (:func:`check_speed_matches_model`).  The thesis's own models were
#: linearized at u0 = 8.81, 16.7 and 33.33 ft/s for its "5, 10 and 20 kt" (5.22, 9.89, 19.75
#: kt: up to 4.4 % from the label); the plant records match to 1e-12.  Neighbouring design
#: speeds of the shipped schedules differ by 6.25 % or more, so a record relabelled with the
#: speed of its neighbour is caught.
SPEED_MATCH_TOL = 0.05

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


def check_speed_matches_model(design: Design, origin: str = "<design>") -> float:
    """ConfigError unless ``design.speed_kt`` is the speed of the model the design stores; returns
    that model speed, kt.

    The linearization speed is read from the kinematics, which no identification changes: for
    straight, level flight ``z' = -u sin(theta) + w cos(theta) + ...`` so ``A[z, theta] = -u0``
    (Table 2.1 order: theta is state 7, z state 9, ft and ft/s).  It must lie within
    :data:`SPEED_MATCH_TOL` of the label, and the record's trim forward speed (``trim.x0[0]``,
    when present) must be that same u0.
    """
    A = np.asarray(design.A, dtype=float)
    if A.shape[0] < 10:
        raise ConfigError(f"{origin}: A has {A.shape[0]} states; a design record needs the 10 of Table 2.1 first")
    u0_fps = -float(A[9, 7])
    model_kt = u0_fps / kt_to_fps(1.0)
    label = float(design.speed_kt)
    if not abs(model_kt - label) <= SPEED_MATCH_TOL * label:
        raise ConfigError(
            f"{origin}: speed_kt {label:g} does not match its model: A[z, theta] = {-u0_fps:.6g} ft/s is a "
            f"linearization at {model_kt:.3g} kt (allowed {SPEED_MATCH_TOL:.0%}); the record was relabelled "
            "or edited: regenerate it with sub-design"
        )
    x0 = (design.trim or {}).get("x0")
    if x0 is not None:
        try:
            u_trim = float(np.asarray(x0, dtype=float).reshape(-1)[0])
        except (TypeError, ValueError, IndexError):
            raise ConfigError(f"{origin}: trim.x0 must be a list of numbers, got {x0!r}") from None
        if not abs(u_trim - u0_fps) <= 1e-3 * abs(u0_fps):
            raise ConfigError(
                f"{origin}: trim.x0[0] = {u_trim:.6g} ft/s is not the forward speed {u0_fps:.6g} ft/s of its A "
                "matrix: the trim and the model come from different records"
            )
    return model_kt


def design_from_dict(data: dict, origin: str = "<dict>") -> Design:
    """Rebuild a :class:`Design` from :func:`design_to_dict` output; ConfigError (a ValueError)
    naming ``origin`` if it is malformed, its speed is outside 5-30 kt or does not match its model."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(
            f"{origin}: not a design record (format {data.get('format') if isinstance(data, dict) else type(data)!r}, "
            f"expected {FORMAT!r})"
        )
    missing = [k for k in ("speed_kt", "A", "B", "C", "G", "H", "params") if k not in data]
    if missing:
        raise ConfigError(f"{origin}: design record lacks {missing}")
    if not isinstance(data["params"], dict):
        raise ConfigError(f"{origin}: params must be a mapping, got {data['params']!r}")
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
        raise ConfigError(f"{origin}: {exc}") from None
    if design.feedforward:
        from .feedforward import check_table  # noqa: PLC0415

        try:
            check_table(design.feedforward, f"{origin}: feedforward")
        except (ValueError, TypeError, KeyError) as exc:
            raise ConfigError(str(exc) if isinstance(exc, ValueError) else f"{origin}: feedforward: {exc}") from None
    wi = design.params.get("integrator_rad_s", 0.0)
    try:
        wi = float(wi or 0.0)
    except (TypeError, ValueError):
        raise ConfigError(f"{origin}: params.integrator_rad_s must be a number, got {wi!r}") from None
    if not (math.isfinite(wi) and wi >= 0.0):
        raise ConfigError(f"{origin}: params.integrator_rad_s must be finite and >= 0, got {wi!r}")
    if wi and design.n_states != 14:
        raise ConfigError(f"{origin}: a design with integral action has 14 states, got {design.n_states}")
    for name in ("A", "B", "C", "G", "H"):
        m = getattr(design, name)
        if not np.all(np.isfinite(m)):
            raise ConfigError(f"{origin}: {name} has non-finite entries")
    lo, hi = SPEED_RANGE_KT
    if not (math.isfinite(design.speed_kt) and lo <= design.speed_kt <= hi):
        raise ConfigError(f"{origin}: speed_kt must be in [{lo:g}, {hi:g}] kt, got {data['speed_kt']!r}")
    check_speed_matches_model(design, origin)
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
    """Read a YAML design record written by :func:`save_record` (ConfigError, one line, if it is
    missing, not valid YAML or not a valid record: :func:`design_from_dict`)."""
    path = os.fspath(path)
    return design_from_dict(read_yaml(path, "design record", ConfigError), origin=path)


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
    data = read_yaml(path, "design or schedule file", ConfigError)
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
    """Record paths listed in a schedule file (``records: [file, ...]``, relative to the file).

    ConfigError (one line) if the file is unreadable, the list is empty or not of strings, or a
    listed record does not exist (all missing ones are named).
    """
    path = os.fspath(path)
    data = read_yaml(path, "schedule file", ConfigError)
    if not isinstance(data, dict) or not isinstance(data.get("records"), list) or not data["records"]:
        raise ConfigError(f"{path}: a schedule file needs a non-empty 'records:' list")
    bad = [r for r in data["records"] if not isinstance(r, str) or not r]
    if bad:
        raise ConfigError(f"{path}: 'records:' must list file names, got {bad}")
    base = os.path.dirname(os.path.abspath(path))
    paths = [r if os.path.isabs(r) else os.path.join(base, r) for r in data["records"]]
    missing = [r for r, p in zip(data["records"], paths) if not os.path.isfile(p)]
    if missing:
        raise ConfigError(f"schedule file {path}: record(s) {missing} not found (relative to {base})")
    return paths


def save_schedule_file(path, record_paths, description="") -> str:
    """Write a schedule file listing ``record_paths`` (stored relative to the file)."""
    path = os.fspath(path)
    base = os.path.dirname(os.path.abspath(path))
    rel = [os.path.relpath(os.path.abspath(p), base) for p in record_paths]
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump({"description": description, "records": rel}, fh, sort_keys=False)
    return path
