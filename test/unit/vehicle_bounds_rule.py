"""The rule that makes ``config/vehicle/bounds.yaml`` from the shipped data sets.

Run ``python test/unit/vehicle_bounds_rule.py > config/vehicle/bounds.yaml`` to regenerate the
file; ``test_config_validation.py`` checks that the shipped file is what this rule gives, so the
provenance written in the file stays true.

The rule, per coefficient the dynamics reads (``sub_sim.vehicle.REQUIRED``):

* the largest magnitude ``M`` of its values over the four shipped data sets
  (``thesis_vehicle.yaml``, ``thesis_vehicle_vortex.yaml``, SUBOFF (Roddy 1990, every
  configuration of Table 4), NPS AUV II (Healey & Lienard 1993, as nondimensionalised in
  ``npsauv.m``; ``Muw`` -> ``Mw``, ``Muq`` -> ``Mq``, ``Zdb2`` -> ``Zdb``, ``Mdb2`` -> ``Mdb``));
* the bound is ``|c| <= 10 M`` (rounded up to two significant digits), a factor of 10 beyond
  the largest value any of these four vehicles has, so a +-20 % perturbation always passes and
  an overflow-sized value (1e308) or a unit slip of 1000 never does;
* where physics fixes the sign (diagonal added mass and direct damping negative; mass,
  inertias and BG positive; drag coefficients not negative) the interval is one-sided; a
  positive quantity also has ``lo = min / 10`` (the smallest data-set value over 10);
* densities, gravity, the length and the stations on the hull have physical bounds
  (:data:`PHYSICAL`, :data:`STATIONS`); ``b1``, zero in every data set, is bounded like ``a1``
  and ``c1``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import yaml

VEHICLE_DIR = Path(__file__).resolve().parents[2] / "config" / "vehicle"
FACTOR = 10.0
#: Sign fixed by physics (Gertler-Hagen axes): diagonal added mass and direct damping are
#: negative (a positive value would make the hull give energy to the motion).
NEGATIVE = ("Xudot", "Yvdot", "Zwdot", "Kpdot", "Mqdot", "Nrdot", "Yv", "Zw", "Kp", "Mq", "Nr")
#: Strictly positive: the mass, the inertias and BG (a submerged hull is stable with G below B).
POSITIVE = ("m", "Ix", "Iy", "Iz", "BG_ft")
#: Drag coefficients are not negative.
NONNEGATIVE = ("Cdy", "Cdz")
#: Bounds set by physics rather than by the data sets: ``name: (lo, hi, source)``.
PHYSICAL = {
    "rho_slug_ft3": (
        1.8,
        2.1,
        "physical: water density, fresh 1.94 and sea 1.98-2.00 slug/ft^3 (1020-1030 kg/m^3), a generous band",
    ),
    "g_fps2": (32.0, 32.4, "physical: gravity, 32.09 (equator) to 32.26 (poles) ft/s^2; standard 32.174"),
    "L_ft": (
        1.0,
        1000.0,
        "physical: hull length, from models (SUBOFF 14 ft) to beyond the longest submarines (575 ft)",
    ),
    "x_sail_over_L": (-1.0, 1.0, "physical: a station on the hull, in lengths L from the origin"),
    "x_vortex_end_over_L": (-1.0, 1.0, "physical: a station on the hull, in lengths L from the origin"),
}
#: Crossflow station tables: ``table: (lo, hi, source)`` for every entry.
STATIONS = {
    "x_over_L": (-1.0, 1.0, "physical: stations on the hull, in lengths L from the origin"),
    "D_over_L": (0.0, 1.0, "physical: hull diameter over L, not negative and less than the length (SUBOFF 0.117)"),
    "H_over_L": (0.0, 1.0, "physical: lateral height (hull + sail) over L, not negative and less than the length"),
    "dx_over_L": (0.0, 1.0, "physical: quadrature weights over L, not negative and each less than the length"),
}
#: Coefficients that are zero in every data set: bounded like these neighbours.
SCALE_FROM = {"b1": ("a1", "c1")}
DATA_SETS = (
    "thesis_vehicle.yaml",
    "thesis_vehicle_vortex.yaml",
    "suboff_roddy_1990.yaml",
    "npsauv_healey_lienard_1993.yaml",
)


def data_set_values(vehicle_dir: Path = VEHICLE_DIR) -> dict:
    """``{coefficient: [(value, file), ...]}`` over the four shipped data sets."""
    out: dict = {}

    def add(k, v, f):
        out.setdefault(k, []).append((float(v), f))

    for f in DATA_SETS[:2]:
        doc = yaml.safe_load((vehicle_dir / f).read_text(encoding="utf-8"))
        for s in ("constants", "mass", "added_mass", "linear", "propulsion", "nonlinear", "crossflow", "vortex"):
            for k, e in (doc.get(s) or {}).items():
                add(k, e["value"], f)
    f = DATA_SETS[2]
    doc = yaml.safe_load((vehicle_dir / f).read_text(encoding="utf-8"))
    for k, v in doc["vertical_plane"].items():
        if k != "G_v":
            add(k, v, f)
    for k, v in doc["horizontal_plane"].items():
        if k == "config2_only":
            for kk, vv in v.items():
                add(kk, vv, f)
        elif k not in ("columns", "G_h"):
            for vv in v:
                add(k, vv, f)
    for cfg in doc["mass_properties"].values():
        for k, v in cfg.items():
            if k.endswith("_prime"):
                add(k[: -len("_prime")], v, f)
    f = DATA_SETS[3]
    doc = yaml.safe_load((vehicle_dir / f).read_text(encoding="utf-8"))
    rename = {"Muw": "Mw", "Muq": "Mq", "Zdb2": "Zdb", "Mdb2": "Mdb"}
    for sec in doc["coefficients"].values():
        for k, v in sec.items():
            add(rename.get(k, k), v, f)
    n = doc["vehicle"]
    r3 = 0.5 * n["rho_kg_m3"] * n["length_m"] ** 3
    r5 = r3 * n["length_m"] ** 2
    add("m", n["mass_kg"] / r3, f)
    for ax in "xyz":
        add(f"I{ax}", n[f"I{ax}_kgm2"] / r5, f)
    add("zG_ft", n["zG_m"] / 0.3048, f)
    add("BG_ft", n["zG_m"] / 0.3048, f)  # origin at the centre of buoyancy: BG = zG
    add("Cdy", doc["crossflow"]["Cdy"], f)
    add("Cdz", doc["crossflow"]["Cdz"], f)
    return out


def _round(x: float, up: bool) -> float:
    """``x`` > 0 rounded up (or down) to two significant digits."""
    e = math.floor(math.log10(x)) - 1
    q = round(x / 10.0**e, 9)
    return float(f"{(math.ceil(q) if up else math.floor(q)) * 10.0**e:.2g}")


def derive_bounds(vehicle_dir: Path = VEHICLE_DIR) -> dict:
    """The content of ``config/vehicle/bounds.yaml`` (coefficients and stations, with sources)."""
    from sub_sim.vehicle import REQUIRED

    values = data_set_values(vehicle_dir)
    coefficients = {}
    for k in REQUIRED:
        if k in PHYSICAL:
            lo, hi, src = PHYSICAL[k]
            coefficients[k] = {"lo": lo, "hi": hi, "source": src}
            continue
        names = SCALE_FROM.get(k, (k,))
        vals = [(v, f) for n in names for v, f in values[n]]
        big, where = max(((abs(v), f) for v, f in vals), key=lambda t: t[0])
        hi = _round(FACTOR * big, up=True)
        basis = (
            f"{FACTOR:g} x the largest |value| of the shipped data sets, {big:.4g} ({where})"
            if names == (k,)
            else f"zero in every data set: bounded like {', '.join(names)}, {FACTOR:g} x {big:.4g} ({where})"
        )
        if k in NEGATIVE:
            lo, hi, basis = -hi, 0.0, basis + "; sign: negative (diagonal added mass / direct damping)"
        elif k in POSITIVE:
            small = min(v for v, _ in vals if v > 0)
            lo = _round(small / FACTOR, up=False)
            basis += f"; positive, at least the smallest value {small:.4g} / {FACTOR:g}"
        elif k in NONNEGATIVE:
            lo, basis = 0.0, basis + "; sign: not negative (a drag coefficient)"
        else:
            lo = -hi
        coefficients[k] = {"lo": lo, "hi": hi, "source": basis}
    stations = {k: {"lo": lo, "hi": hi, "source": src} for k, (lo, hi, src) in STATIONS.items()}
    return {"coefficients": coefficients, "stations": stations}


HEADER = """\
# Physical bounds of every vehicle coefficient (sub_sim.vehicle.check_vehicle): a vehicle file
# with a value outside [lo, hi] is refused with a one-line error naming the coefficient.
# Generated by `python test/unit/vehicle_bounds_rule.py > config/vehicle/bounds.yaml` from the
# shipped data sets (thesis_vehicle*.yaml, SUBOFF, NPS AUV II) with the rule stated in that
# script: 10 x the largest magnitude in any of the four vehicles (two significant digits, rounded
# outwards), one-sided where physics fixes the sign, physical limits for density, gravity,
# length and stations.  test/unit/test_config_validation.py checks the file is what the rule
# gives and that +-20 % perturbations of the shipped vehicle pass.
"""


def bounds_yaml(vehicle_dir: Path = VEHICLE_DIR) -> str:
    doc = {
        "flyable": False,
        "flyable_reason": "the bounds every vehicle file is checked against (sub_sim.vehicle), not a vehicle",
        "factor": FACTOR,
        "data_sets": list(DATA_SETS),
        **derive_bounds(vehicle_dir),
    }
    return HEADER + yaml.safe_dump(doc, sort_keys=False, width=200)


if __name__ == "__main__":
    sys.stdout.write(bounds_yaml())
