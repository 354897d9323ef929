"""Vehicle description: constants, mass properties and hydrodynamic coefficients, from YAML.

The coefficients are Gertler-Hagen (NSRDC 2510) nondimensional "prime" coefficients on the
vehicle length L (ft): forces on ``rho/2 L^2 u^2``, moments on ``rho/2 L^3 u^2``; velocities
ft/s, rates rad/s, deflections rad.  Every number in the YAML file carries its provenance
(``{value: ..., source: ...}``); :func:`load_vehicle` keeps both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .config_data import config_file

__all__ = ["DEFAULT_VEHICLE_PATH", "Vehicle", "load_vehicle", "COEFFICIENT_SECTIONS"]

#: The thesis vehicle, from the shipped config/ (source tree or installed share/; see config_data).
DEFAULT_VEHICLE_PATH = config_file("vehicle", "thesis_vehicle.yaml", must_exist=False)

#: YAML sections whose entries are scalar coefficients (flattened into ``Vehicle.c``).
COEFFICIENT_SECTIONS = ("constants", "mass", "added_mass", "linear", "propulsion", "nonlinear", "crossflow", "vortex")

#: Crossflow quadrature tables (stations, over L): position from the origin (+ forward), hull
#: diameter, lateral height (hull + sail) and quadrature weight.
STATION_TABLES = ("x_over_L", "D_over_L", "H_over_L", "dx_over_L")

#: Every scalar the dynamics reads; missing ones raise KeyError naming them.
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
        missing = [k for k in REQUIRED if k not in self.c]
        if missing:
            raise KeyError(f"vehicle {self.name!r} lacks coefficients {missing}")
        for k, v in self.c.items():
            if not math.isfinite(v):
                raise ValueError(f"vehicle {self.name!r}: coefficient {k}={v!r} is not finite")
        for k in STATION_TABLES:
            if k not in self.stations:
                raise KeyError(f"vehicle {self.name!r} lacks crossflow stations table {k!r}")
        n = len(self.stations["x_over_L"])
        if any(len(self.stations[k]) != n for k in STATION_TABLES):
            raise ValueError(f"vehicle {self.name!r}: station tables differ in length")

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
                raise KeyError(f"unknown coefficient {k!r}")
            c[k] = float(v)
            src[k] = "overridden in code"
        return Vehicle(
            name=self.name, c=c, source=src, stations=dict(self.stations), meta=dict(self.meta), path=self.path
        )


def _scalar(section, key, entry):
    if isinstance(entry, dict):
        if "value" not in entry:
            raise ValueError(f"{section}.{key}: entry needs 'value' and 'source', got {entry!r}")
        return float(entry["value"]), str(entry.get("source", ""))
    return float(entry), ""


def load_vehicle(path=None) -> Vehicle:
    """Load a vehicle YAML file (default ``config/vehicle/thesis_vehicle.yaml``).

    Raises
    ------
    KeyError
        If a coefficient the dynamics needs is missing (named in the message).
    """
    p = Path(path) if path is not None else DEFAULT_VEHICLE_PATH
    with open(p) as fh:
        doc = yaml.safe_load(fh)
    c, src = {}, {}
    for section in COEFFICIENT_SECTIONS:
        for key, entry in (doc.get(section) or {}).items():
            if key in c:
                raise ValueError(f"{p}: coefficient {key!r} appears twice")
            c[key], src[key] = _scalar(section, key, entry)
    st = doc.get("stations") or {}
    stations = {k: [float(v) for v in st[k]] for k in STATION_TABLES if k in st}
    src["stations"] = str(st.get("source", ""))
    return Vehicle(
        name=str(doc.get("name", p.stem)), c=c, source=src, stations=stations, meta=doc.get("meta") or {}, path=str(p)
    )
