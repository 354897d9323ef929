"""Vehicle description: constants, mass properties and hydrodynamic coefficients, from YAML.

The coefficients are Gertler-Hagen (NSRDC 2510) nondimensional "prime" coefficients on the
vehicle length L (ft): forces on ``rho/2 L^2 u^2``, moments on ``rho/2 L^3 u^2``; velocities
ft/s, rates rad/s, deflections rad.  Every number in the YAML file carries its provenance
(``{value: ..., source: ...}``); :func:`load_vehicle` keeps both.

Validation lives here (:class:`VehicleError`, one line naming the file and the key): a file
that is missing or not valid YAML, a source data set marked ``flyable: false`` (SUBOFF, NPS
AUV II: their reason is quoted), missing or unknown coefficients, a value that is not a
number, and a coefficient that is not finite or lies outside the physical bounds of
``config/vehicle/bounds.yaml`` (per coefficient, derived from the shipped data sets with a
factor of 10, signs where physics fixes them; see that file's header) or a mass matrix that
is not positive definite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from .config_data import config_file, read_yaml

__all__ = [
    "DEFAULT_VEHICLE_PATH",
    "BOUNDS_PATH",
    "Vehicle",
    "VehicleError",
    "MissingCoefficients",
    "load_vehicle",
    "load_bounds",
    "check_vehicle",
    "COEFFICIENT_SECTIONS",
]

#: The thesis vehicle, from the shipped config/ (source tree or installed share/; see config_data).
DEFAULT_VEHICLE_PATH = config_file("vehicle", "thesis_vehicle.yaml", must_exist=False)
#: The physical bounds every loaded vehicle is checked against (with their provenance).
BOUNDS_PATH = config_file("vehicle", "bounds.yaml", must_exist=False)


class VehicleError(ValueError):
    """A vehicle that cannot be flown; the one-line message names the file and the key."""


class MissingCoefficients(VehicleError, KeyError):
    """Coefficients (or station tables) the dynamics needs are missing (all named in one line)."""

    __str__ = ValueError.__str__  # the message as written, not KeyError's quoted repr


#: YAML sections whose entries are scalar coefficients (flattened into ``Vehicle.c``).
COEFFICIENT_SECTIONS = ("constants", "mass", "added_mass", "linear", "propulsion", "nonlinear", "crossflow", "vortex")

#: Crossflow quadrature tables (stations, over L): position from the origin (+ forward), hull
#: diameter, lateral height (hull + sail) and quadrature weight.
STATION_TABLES = ("x_over_L", "D_over_L", "H_over_L", "dx_over_L")

#: Every scalar the dynamics reads; missing ones raise MissingCoefficients (a KeyError) naming them.
REQUIRED = (
    "rho_slug_ft3",
    "g_fps2",
    "L_ft",
    "m",
    "Ix",
    "Iy",
    "Iz",
    "zG_ft",
    "BG_ft",
    "Xudot",
    "Yvdot",
    "Ypdot",
    "Yrdot",
    "Zwdot",
    "Zqdot",
    "Kvdot",
    "Kpdot",
    "Krdot",
    "Mwdot",
    "Mqdot",
    "Nvdot",
    "Npdot",
    "Nrdot",
    "Yv",
    "Yp",
    "Yr",
    "Ydr",
    "Zw",
    "Zq",
    "Zds",
    "Zdb",
    "Kv",
    "Kp",
    "Kr",
    "Kdr",
    "Mw",
    "Mq",
    "Mds",
    "Mdb",
    "Nv",
    "Np",
    "Nr",
    "Ndr",
    "a1",
    "b1",
    "c1",
    "Keta",
    "Xvv",
    "Xww",
    "Xvr",
    "Xwq",
    "Xqq",
    "Xrr",
    "Xdsds",
    "Xdrdr",
    "Xdbdb",
    "Zvv",
    "Zvr",
    "Zrr",
    "Mvv",
    "Mvr",
    "Mrr",
    "Cdy",
    "Cdz",
    "Cv",
    "x_sail_over_L",
    "x_vortex_end_over_L",
)


@dataclass
class Vehicle:
    """A parsed vehicle file.

    Attributes
    ----------
    name : str
    c : dict
        Scalar coefficients by name (prime system unless the name carries a unit).
    source : dict
        Provenance string of every scalar and table, by name.
    stations : dict
        Crossflow quadrature: ``x_over_L`` (station from the origin, + forward), ``D_over_L``
        (hull diameter), ``H_over_L`` (lateral height, hull + sail), ``dx_over_L`` (weight).
    meta : dict
        Free-form metadata (description, identification summary).
    """

    name: str
    c: dict
    source: dict = field(default_factory=dict)
    stations: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    path: str = ""

    def __post_init__(self):
        who = self.path or f"vehicle {self.name!r}"
        missing = [k for k in REQUIRED if k not in self.c]
        if missing:
            raise MissingCoefficients(
                f"{who} lacks {len(missing)} coefficient(s) the dynamics needs: {', '.join(missing)}"
            )
        for k, v in self.c.items():
            if not math.isfinite(v):
                raise VehicleError(f"{who}: coefficient {k} = {v!r} is not finite")
        absent = [k for k in STATION_TABLES if k not in self.stations]
        if absent:
            raise MissingCoefficients(
                f"{who} lacks the crossflow station table(s) stations.{', stations.'.join(absent)}"
            )
        n = len(self.stations["x_over_L"])
        if n == 0 or any(len(self.stations[k]) != n for k in STATION_TABLES):
            lens = {k: len(self.stations[k]) for k in STATION_TABLES}
            raise VehicleError(f"{who}: the station tables must be non-empty and of one length, got {lens}")
        for k in STATION_TABLES:
            bad = [v for v in self.stations[k] if not math.isfinite(v)]
            if bad:
                raise VehicleError(f"{who}: stations.{k} has non-finite entries {bad}")

    # -- dimensional helpers --------------------------------------------------------------
    @property
    def L(self) -> float:
        """Length L, ft."""
        return self.c["L_ft"]

    @property
    def half_rho(self) -> float:
        """rho/2, slug/ft^3."""
        return 0.5 * self.c["rho_slug_ft3"]

    @property
    def mass_slug(self) -> float:
        """Mass m, slug (= displaced water; the vehicle is neutrally buoyant)."""
        return self.c["m"] * self.half_rho * self.L**3

    @property
    def weight_lbf(self) -> float:
        """Weight W = buoyancy B, lbf."""
        return self.mass_slug * self.c["g_fps2"]

    def mass_matrix(self) -> np.ndarray:
        """The constant 6x6 mass matrix M (rigid body + added mass) of ``M nu_dot = f``.

        Rows surge, sway, heave, roll, pitch, yaw; columns u, v, w, p, q, r (Appendix B
        left-hand sides; x_G = y_G = 0, products of inertia zero).
        """
        c = self.c
        h, L = self.half_rho, self.L
        m = self.mass_slug
        zg = c["zG_ft"]
        f3, f4, f5 = h * L**3, h * L**4, h * L**5
        M = np.zeros((6, 6))
        M[0, 0] = m - f3 * c["Xudot"]
        M[0, 4] = m * zg
        M[1, 1] = m - f3 * c["Yvdot"]
        M[1, 3] = -(m * zg + f4 * c["Ypdot"])
        M[1, 5] = -f4 * c["Yrdot"]
        M[2, 2] = m - f3 * c["Zwdot"]
        M[2, 4] = -f4 * c["Zqdot"]
        M[3, 1] = -(m * zg + f4 * c["Kvdot"])
        M[3, 3] = f5 * (c["Ix"] - c["Kpdot"])
        M[3, 5] = -f5 * c["Krdot"]
        M[4, 0] = m * zg
        M[4, 2] = -f4 * c["Mwdot"]
        M[4, 4] = f5 * (c["Iy"] - c["Mqdot"])
        M[5, 1] = -f4 * c["Nvdot"]
        M[5, 3] = -f5 * c["Npdot"]
        M[5, 5] = f5 * (c["Iz"] - c["Nrdot"])
        return M

    def with_coefficients(self, **values) -> "Vehicle":
        """A copy with some scalar coefficients replaced (provenance marked as overridden)."""
        c = dict(self.c)
        src = dict(self.source)
        for k, v in values.items():
            if k not in c:
                raise MissingCoefficients(f"unknown coefficient {k!r}")
            c[k] = float(v)
            src[k] = "overridden in code"
        out = Vehicle(
            name=self.name, c=c, source=src, stations=dict(self.stations), meta=dict(self.meta), path=self.path
        )
        check_vehicle(out, names=list(values))
        return out


#: Top-level keys of a vehicle file besides the coefficient sections.
_OTHER_KEYS = ("name", "meta", "stations", "flyable", "flyable_reason")


def _number(where, key, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VehicleError(f"{where}: {key} must be a number, got {value!r}")
    return float(value)


def _scalar(where, section, key, entry):
    if isinstance(entry, dict):
        if "value" not in entry:
            raise VehicleError(f"{where}: {section}.{key} needs 'value' and 'source', got {entry!r}")
        return _number(where, f"{section}.{key}", entry["value"]), str(entry.get("source", ""))
    return _number(where, f"{section}.{key}", entry), ""


@lru_cache(maxsize=4)
def load_bounds(path=None) -> dict:
    """The physical bounds: ``{"coefficients": {name: (lo, hi, source)}, "stations": {table: (lo, hi, source)}}``.

    From ``config/vehicle/bounds.yaml`` (default); VehicleError if it is missing or malformed.
    """
    p = Path(path) if path is not None else BOUNDS_PATH
    doc = read_yaml(p, "vehicle bounds file", VehicleError)
    out = {}
    for part, names in (("coefficients", REQUIRED), ("stations", STATION_TABLES)):
        table = (doc or {}).get(part) if isinstance(doc, dict) else None
        if not isinstance(table, dict):
            raise VehicleError(f"vehicle bounds file {p}: needs a '{part}' mapping")
        missing = [k for k in names if k not in table]
        if missing:
            raise VehicleError(f"vehicle bounds file {p}: no bounds for {', '.join(missing)}")
        out[part] = {}
        for k in names:
            e = table[k]
            if not isinstance(e, dict) or not {"lo", "hi", "source"} <= set(e):
                raise VehicleError(f"vehicle bounds file {p}: {part}.{k} needs lo, hi and source, got {e!r}")
            lo, hi = _number(str(p), f"{part}.{k}.lo", e["lo"]), _number(str(p), f"{part}.{k}.hi", e["hi"])
            if not lo <= hi:
                raise VehicleError(f"vehicle bounds file {p}: {part}.{k}: lo {lo!r} > hi {hi!r}")
            out[part][k] = (lo, hi, str(e["source"]))
    return out


def check_vehicle(vehicle: "Vehicle", bounds=None, names=None) -> None:
    """VehicleError (one line: the file, each bad coefficient, its value and its bounds) unless
    every coefficient (or those of ``names``) and station lies within :func:`load_bounds` and
    the mass matrix is positive definite (the kinetic energy of any motion is positive)."""
    b = bounds if bounds is not None else load_bounds()
    who = vehicle.path or f"vehicle {vehicle.name!r}"
    bad = []
    for k in names if names is not None else REQUIRED:
        lo, hi, _ = b["coefficients"][k]
        v = vehicle.c[k]
        if not lo <= v <= hi:
            bad.append(f"{k} = {v:.6g} outside [{lo:g}, {hi:g}]")
    if names is None:
        for k in STATION_TABLES:
            lo, hi, _ = b["stations"][k]
            out = [v for v in vehicle.stations[k] if not lo <= v <= hi]
            if out:
                bad.append(f"stations.{k} has {out[:3]} outside [{lo:g}, {hi:g}]")
    if bad:
        src = Path(BOUNDS_PATH).name if bounds is None else "the given bounds"
        raise VehicleError(f"{who}: absurd coefficient(s) ({src}): {'; '.join(bad)}")
    M = vehicle.mass_matrix()
    eig = np.linalg.eigvalsh(0.5 * (M + M.T))
    if not eig[0] > 0.0:
        raise VehicleError(
            f"{who}: the mass matrix (rigid body + added mass) is not positive definite "
            f"(smallest eigenvalue of its symmetric part {eig[0]:.3g}): check the mass, inertia and added-mass terms"
        )


def load_vehicle(path=None) -> Vehicle:
    """Load a vehicle YAML file (default ``config/vehicle/thesis_vehicle.yaml``) and check it.

    Raises
    ------
    VehicleError
        The file is missing or not valid YAML, is a source data set (``flyable: false``), has an
        unknown key or a value that is not a number, or a coefficient outside
        :func:`load_bounds` (one line naming the file and the key).
    MissingCoefficients
        (a VehicleError and a KeyError) If coefficients the dynamics needs are missing (all named).
    """
    p = Path(path) if path is not None else DEFAULT_VEHICLE_PATH
    doc = read_yaml(p, "vehicle file", VehicleError)
    if not isinstance(doc, dict):
        raise VehicleError(f"vehicle file {p}: expected a mapping of sections, got {type(doc).__name__}")
    if doc.get("flyable", True) is False:
        why = doc.get("flyable_reason") or "no reason given"
        raise VehicleError(f"{p} is a source data set, not a flyable vehicle: {' '.join(str(why).split())}")
    unknown = sorted(str(k) for k in doc if k not in COEFFICIENT_SECTIONS and k not in _OTHER_KEYS)
    if unknown:
        raise VehicleError(
            f"vehicle file {p}: unknown section(s) {unknown} (known: {', '.join(COEFFICIENT_SECTIONS + _OTHER_KEYS)})"
        )
    c, src = {}, {}
    for section in COEFFICIENT_SECTIONS:
        entries = doc.get(section) or {}
        if not isinstance(entries, dict):
            raise VehicleError(f"vehicle file {p}: section {section!r} must be a mapping, got {type(entries).__name__}")
        for key, entry in entries.items():
            if key in c:
                raise VehicleError(f"vehicle file {p}: coefficient {key!r} appears twice")
            c[key], src[key] = _scalar(str(p), section, key, entry)
    extra = sorted(k for k in c if k not in REQUIRED)
    if extra:
        raise VehicleError(f"vehicle file {p}: unknown coefficient(s) {extra} (the dynamics reads none of them)")
    st = doc.get("stations") or {}
    if not isinstance(st, dict):
        raise VehicleError(f"vehicle file {p}: 'stations' must be a mapping, got {type(st).__name__}")
    stations = {}
    for k in STATION_TABLES:
        if k in st:
            if not isinstance(st[k], list):
                raise VehicleError(f"vehicle file {p}: stations.{k} must be a list, got {st[k]!r}")
            stations[k] = [_number(str(p), f"stations.{k}[{i}]", v) for i, v in enumerate(st[k])]
    src["stations"] = str(st.get("source", ""))
    v = Vehicle(
        name=str(doc.get("name", p.stem)), c=c, source=src, stations=stations, meta=doc.get("meta") or {}, path=str(p)
    )
    check_vehicle(v)
    return v
