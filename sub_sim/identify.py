"""Identification of the thesis vehicle: regenerates ``config/vehicle/thesis_vehicle.yaml``.

Milliken (1984) prints the linear models (Ap = M^-1 A, Bp = M^-1 B at 5, 10, 20 kt) but not the
NSRDC coefficients.  The procedure (``shared/vehicle-data/MODELING-NOTES.md`` section 5):

1. **Assumed scale and mass.** L = 300 ft (the length at which the identified Y_v' and N_r'
   match SUBOFF), sea water rho = 1.9905 slug/ft^3; m', I_y' = I_z' and the added masses
   Z_wdot, M_wdot, M_qdot, Y_vdot, Y_rdot, N_vdot, N_rdot from Roddy (1990, SUBOFF, Table 1 and 4);
   X_udot/m' and K_pdot/I_x from NPS AUV II (Healey & Lienard 1993).  Five mass-matrix entries
   (z_G, Z_qdot, I_x, Y_pdot = K_vdot, N_pdot = K_rdot) are then solved so that M^-1 reproduces
   the five structural ratios the thesis matrices reveal (gravity and propeller-torque columns).
2. **Linear coefficients by least squares.** With M fixed, every linear coefficient moves one
   entry of ``M Ap``; a least-squares fit over the three speeds gives one nondimensional set
   (G&H scaling: velocity terms ~u0, control terms ~u0^2, hydrostatics constant).
3. **Refinement.** Starting from step 2, the linear set is adjusted (scipy least_squares) to the
   printed eigenvalues and transmission zeros (Tables 2.2, 2.3, D.2, E.2) and to the psi/z
   singular values of the corrected thesis models, with a penalty on moving away from step 2.
4. **Nonlinear priors.** Second-order terms from NPS AUV II, scaled by m'/m'_NPS (the ratio of
   slenderness), except its direct heave forces Z_vv, Z_vr, Z_rr (see ``REJECTED_PRIORS``); hull
   diameter profile D(x) from the SUBOFF offsets, sail from SUBOFF geometry.
5. **Calibration** of three scalars to the 100 s open-loop anchors of section 2.3.6 (2 deg rudder:
   psi = -60 deg, z = +47 ft; 2 deg sternplane: z = +574 ft): the lateral and vertical crossflow
   drag coefficients C_dy, C_dz and the dive-in-turn pitch moment M_vv' (with ``--vortex``: the
   vortex coefficient C_v instead of M_vv', which is then zero).

Run ``python -m sub_sim.identify`` (``sub-sim identify``); it writes the YAML with the
provenance of every number and prints the fit figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from scipy import optimize

from . import thesis_tables as T
from .linearize import transmission_zeros
from .thesis_models import THESIS_U0_FPS, thesis_model
from .units import fps_to_kt
from .vehicle import DEFAULT_VEHICLE_PATH

__all__ = [
    "identify",
    "main",
    "CONFIG_DIR",
    "FITTED_LINEAR",
    "ANCHORS",
    "THESIS_POLES",
    "THESIS_ZEROS",
    "match_errors",
    "sv_db",
    "SV_FREQS",
]

CONFIG_DIR = DEFAULT_VEHICLE_PATH.parent  # config/vehicle (source tree or installed share/)
SUBOFF = CONFIG_DIR / "suboff_roddy_1990.yaml"
NPS = CONFIG_DIR / "npsauv_healey_lienard_1993.yaml"

L_FT = 300.0
RHO = 1.9905
G = 32.174
SPEEDS = (5.0, 10.0, 20.0)

#: Linear coefficients fitted in steps 2-3 (prime system), plus BG_ft.
FITTED_LINEAR = (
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
    "Keta",
    "Mw",
    "Mq",
    "Mds",
    "Mdb",
    "Nv",
    "Np",
    "Nr",
    "Ndr",
    "a1",
    "BG_ft",
)
#: The 100 s anchors of section 2.3.6 at 20 kt (thesis values).
ANCHORS = {"rudder_psi_deg": -60.0, "rudder_z_ft": 47.0, "sternplane_z_ft": 574.0}


def _drop_lags(poles):
    p = list(poles)
    for _ in range(2):
        i = int(np.argmin([abs(x + 0.1) for x in p]))
        p.pop(i)
    return np.array(p, dtype=complex)


THESIS_POLES = {20.0: np.array(T.POLES20, complex), 10.0: _drop_lags(T.POLES10), 5.0: _drop_lags(T.POLES5)}
THESIS_ZEROS = {
    20.0: np.array(T.ZEROS20, complex),
    10.0: np.array(T.ZEROS10, complex),
    5.0: np.array(T.ZEROS5, complex),
}
SV_FREQS = np.logspace(np.log10(0.003), 0.0, 25)


def match_errors(computed, reference, zero_tol=1e-6):
    """Pair computed and reference roots (assignment on distance) and return relative errors.

    Returns (pairs, errors): pairs is a list of (reference, computed) and errors the relative
    error |c - r| / |r| (absolute |c| for reference roots at the origin).
    """
    from scipy.optimize import linear_sum_assignment

    c = np.asarray(computed, complex)
    r = np.asarray(reference, complex)
    cost = np.abs(r[:, None] - c[None, :]) / np.maximum(np.abs(r[:, None]), 1e-3)
    ri, ci = linear_sum_assignment(cost)
    pairs, errs = [], []
    for i, j in zip(ri, ci):
        pairs.append((r[i], c[j]))
        errs.append(abs(c[j]) if abs(r[i]) < zero_tol else abs(c[j] - r[i]) / abs(r[i]))
    return pairs, np.array(errs)


def sv_db(A, B, C, freqs=SV_FREQS):
    """Singular values (dB, descending, shape (len(freqs), 2)) of C (jwI - A)^-1 B."""
    n = A.shape[0]
    out = np.empty((len(freqs), min(B.shape[1], C.shape[0])))
    for k, w in enumerate(freqs):
        G_ = C @ np.linalg.solve(1j * w * np.eye(n) - A, B)
        out[k] = 20 * np.log10(np.linalg.svd(G_, compute_uv=False))
    return out


# ------------------------------------------------------------------------------------------
def _load(path):
    with open(path) as fh:
        return yaml.safe_load(fh)


def _entry(value, source):
    return {"value": float(value), "source": source}


def mass_properties(suboff, nps):
    """Step 1: the mass matrix (prime values) and its provenance."""
    vp = suboff["vertical_plane"]
    hp = suboff["horizontal_plane"]
    mp = suboff["mass_properties"]["config1_vertical_fully_appended"]["m_prime"]
    Iyp = suboff["mass_properties"]["config1_vertical_fully_appended"]["Iy_prime"]
    Izp = suboff["mass_properties"]["config2_horizontal_fully_appended"]["Iz_prime"]
    n = nps["vehicle"]
    rho_si = n["rho_kg_m3"]
    Ln = n["length_m"]
    m_nps = n["mass_kg"] / (0.5 * rho_si * Ln**3)
    Ix_nps = n["Ix_kgm2"] / (0.5 * rho_si * Ln**5)
    co = nps["coefficients"]
    R = "Roddy 1990 (SUBOFF), "
    c = {
        "m": _entry(mp, R + "Table 1 config 1 m'"),
        "Iy": _entry(Iyp, R + "Table 1 config 1 Iy'"),
        "Iz": _entry(Izp, R + "Table 1 config 2 Iz'"),
        "Xudot": _entry(
            co["surge"]["Xudot"] / m_nps * mp,
            f"NPS AUV II Xudot'/m' = {co['surge']['Xudot']}/{m_nps:.5f} times SUBOFF m'",
        ),
        "Yvdot": _entry(hp["Yvdot"][4], R + "Table 4 config 2 Yvdot'"),
        "Yrdot": _entry(hp["Yrdot"][4], R + "Table 4 config 2 Yrdot'"),
        "Zwdot": _entry(vp["Zwdot"], R + "Table 4 config 1 Zwdot'"),
        "Mwdot": _entry(vp["Mwdot"], R + "Table 4 config 1 Mwdot'"),
        "Mqdot": _entry(vp["Mqdot"], R + "Table 4 config 1 Mqdot'"),
        "Nvdot": _entry(hp["Nvdot"][4], R + "Table 4 config 2 Nvdot'"),
        "Nrdot": _entry(hp["Nrdot"][4], R + "Table 4 config 2 Nrdot'"),
    }
    kp_ratio = co["roll"]["Kpdot"] / Ix_nps
    A20 = thesis_model(20.0).A
    # structural ratios of the thesis 20 kt matrix (gravity and propeller-torque columns)
    targets = {
        "uq": A20[0, 4] / A20[4, 4],  # Minv[u,q]/Minv[q,q]  (u-row couples through qdot only)
        "wq": A20[2, 7] / A20[4, 7],  # Minv[w,q]/Minv[q,q]  (theta column)
        "vp": A20[1, 6] / A20[3, 6],  # Minv[v,p]/Minv[p,p]  (phi column)
        "rp": A20[5, 6] / A20[3, 6],  # Minv[r,p]/Minv[p,p]
        "pq": A20[3, 6] / A20[4, 7],  # Minv[p,p]/Minv[q,q]  (same BG in roll and pitch)
    }
    base = {k: v["value"] for k, v in c.items()}

    def build(y):
        zg, zqd, ix, ypd, npd = y
        cc = dict(base, zG_ft=zg, Zqdot=zqd, Ix=ix, Kpdot=kp_ratio * ix, Ypdot=ypd, Kvdot=ypd, Npdot=npd, Krdot=npd)
        return cc

    def minv(cc):
        return np.linalg.inv(_mass_matrix(cc))

    def resid(y):
        Mi = minv(build(y))
        return np.array(
            [
                Mi[0, 4] / Mi[4, 4] - targets["uq"],
                Mi[2, 4] / Mi[4, 4] - targets["wq"],
                Mi[1, 3] / Mi[3, 3] - targets["vp"],
                (Mi[5, 3] / Mi[3, 3] - targets["rp"]) * 100.0,
                (Mi[3, 3] / Mi[4, 4] - targets["pq"]) / 64.0,
            ]
        )

    y0 = np.array([0.1, -0.0006, Iyp / 60.0, -0.0005, 0.0])
    sol = optimize.least_squares(resid, y0, x_scale=[0.1, 1e-3, 1e-5, 1e-3, 1e-4], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    zg, zqd, ix, ypd, npd = sol.x
    why = "solved (identify.py step 1) so that M^-1 reproduces the thesis's structural ratios " + ", ".join(
        f"{k}={v:.5g}" for k, v in targets.items()
    )
    c.update(
        {
            "zG_ft": _entry(zg, why),
            "Zqdot": _entry(zqd, why),
            "Ix": _entry(ix, why),
            "Kpdot": _entry(kp_ratio * ix, f"NPS AUV II Kpdot'/Ix' = {kp_ratio:.4f} times Ix'"),
            "Ypdot": _entry(ypd, why),
            "Kvdot": _entry(ypd, "= Ypdot (symmetry of the added-mass matrix)"),
            "Npdot": _entry(npd, why),
            "Krdot": _entry(npd, "= Npdot (symmetry of the added-mass matrix)"),
        }
    )
    return c, float(np.max(np.abs(resid(sol.x)))), targets


def _mass_matrix(cc):
    return _vehicle_from_values(cc).mass_matrix()


def _vehicle_from_values(values, stations=None):
    """A Vehicle from a plain value dict (coefficients it does not give are zero)."""
    from .vehicle import REQUIRED, Vehicle

    c = {k: 0.0 for k in REQUIRED}
    c.update({"rho_slug_ft3": RHO, "g_fps2": G, "L_ft": L_FT, "x_sail_over_L": 0.2, "x_vortex_end_over_L": -0.25})
    c.update({k: float(v) for k, v in values.items()})
    st = stations or {"x_over_L": [0.0], "D_over_L": [0.0], "H_over_L": [0.0], "dx_over_L": [0.0]}
    return Vehicle(name="identification", c=c, stations=st)


def stations(suboff, n_hull=8):
    """Step 4: crossflow quadrature from the SUBOFF offsets (Roddy Table 2) scaled to L.

    Gauss-Legendre stations along the hull (x/L from the origin at the SUBOFF LCB, + forward)
    with the local diameter, plus one sail station (lateral height only).
    """
    g = suboff["vehicle"]
    off = suboff["hull_offsets_table2"]
    s_end = off["station"][-1]
    loa = g["LOA_ft"]
    dmax = g["diameter_ft"] / loa
    xi_origin = g["LCB_ft_from_FP"] / loa
    xg, wg = np.polynomial.legendre.leggauss(n_hull)
    xi = 0.5 * (xg + 1.0)  # from the nose, fraction of length
    wt = 0.5 * wg
    rad = np.interp(xi * s_end, off["station"], off["B_over_Bx"])
    D = rad * dmax
    x = xi_origin - xi
    sail = g["sail"]
    x_sail = xi_origin - (sail["FP_to_LE_ft"] + 0.5 * sail["root_chord_ft"]) / loa
    sail_area = sail["span_ft"] * sail["root_chord_ft"] / loa**2
    tab = {
        "x_over_L": [float(v) for v in x] + [float(x_sail)],
        "D_over_L": [float(v) for v in D] + [0.0],
        "H_over_L": [float(v) for v in D] + [float(sail["span_ft"] / loa)],
        "dx_over_L": [float(v) for v in wt] + [float(sail["root_chord_ft"] / loa)],
        "source": (
            f"{n_hull}-point Gauss-Legendre stations along the hull, diameter interpolated in the "
            "SUBOFF offsets (Roddy 1990 Table 2; D_max/L = 1.6667/14.2917), origin at the SUBOFF LCB "
            "(6.6042 ft from FP); last station = sail (span 0.729 ft, chord 1.208 ft, leading edge "
            "3.033 ft from FP), lateral area only; all scaled to L"
        ),
    }
    return tab, float(x_sail), float(sail_area)


#: NPS AUV II second-order terms not used, and why (checked with ``bench/bench_plant.py --closed-loop``).
REJECTED_PRIORS = dict.fromkeys(
    ("Zvv", "Zvr", "Zrr"),
    (
        "the direct heave forces of a sail-less AUV in a turn; with them (and M_vv recalibrated) the thesis's "
        "20 kt design turning 30 deg gives a 5.6 ft depth excursion at 20 kt (thesis Figure 4.14: 3.3 ft) and "
        "the vehicle rises in low-speed turns, against the thesis's 'tendency to dive in a turn'"
    ),
)


def nonlinear_priors(nps, mp):
    """Step 4: second-order coefficients from NPS AUV II scaled by m'/m'_NPS."""
    n = nps["vehicle"]
    m_nps = n["mass_kg"] / (0.5 * n["rho_kg_m3"] * n["length_m"] ** 3)
    s = mp / m_nps
    co = nps["coefficients"]
    pick = {
        "Xvv": ("surge", "Xvv"),
        "Xww": ("surge", "Xww"),
        "Xvr": ("surge", "Xvr"),
        "Xwq": ("surge", "Xwq"),
        "Xqq": ("surge", "Xqq"),
        "Xrr": ("surge", "Xrr"),
        "Xdsds": ("surge", "Xdsds"),
        "Xdrdr": ("surge", "Xdrdr"),
        "Xdbdb": ("surge", "Xdsds"),
        "Zvv": ("heave", "Zvv"),
        "Zvr": ("heave", "Zvr"),
        "Zrr": ("heave", "Zrr"),
        "Mvr": ("pitch", "Mvr"),
        "Mrr": ("pitch", "Mrr"),
    }
    out = {}
    for k in REJECTED_PRIORS:
        sec, name = pick.pop(k)
        out[k] = _entry(
            0.0, f"zero: NPS AUV II prior {name}' = {co[sec][name]} (x {s:.4f}) rejected; " + REJECTED_PRIORS[k]
        )
    for k, (sec, name) in pick.items():
        out[k] = _entry(
            co[sec][name] * s,
            f"NPS AUV II {name}' = {co[sec][name]} (Healey & Lienard 1993 via "
            f"MSS npsauv.m) times m'/m'_NPS = {s:.4f}"
            + (" (bow-plane drag by analogy with the sternplanes)" if k == "Xdbdb" else ""),
        )
    return out, s, co["pitch"]["Mvv"] * s


# ------------------------------------------------------------------------------------------
class _LinearBasis:
    """Ap(theta) = J0 + sum theta_i J_i at each thesis trim speed (the dynamics is affine in them)."""

    def __init__(self, base_values, st):
        from .plant import NonlinearPlant
        from .linearize import jacobians

        self.names = FITTED_LINEAR
        self.J0, self.Ji, self.B0, self.Bi = {}, {}, {}, {}
        zero = dict(base_values, **{k: 0.0 for k in FITTED_LINEAR})
        for s in SPEEDS:
            u0 = THESIS_U0_FPS[s]
            x0 = np.zeros(13)
            x0[0] = x0[12] = u0

            def jac(vals):
                pl = NonlinearPlant(_vehicle_from_values(vals, st))
                return jacobians(pl, x0, np.zeros(3))

            A0, B0 = jac(zero)
            self.J0[s], self.B0[s] = A0, B0
            self.Ji[s], self.Bi[s] = [], []
            for k in FITTED_LINEAR:
                scale = 1.0 if k == "BG_ft" else 1e-2
                A1, B1 = jac(dict(zero, **{k: scale}))
                self.Ji[s].append((A1 - A0) / scale)
                self.Bi[s].append((B1 - B0) / scale)

    def matrices(self, theta, s):
        A = self.J0[s] + sum(t * J for t, J in zip(theta, self.Ji[s]))
        B = self.B0[s] + sum(t * J for t, J in zip(theta, self.Bi[s]))
        return A, B


def fit_linear(basis, M6):
    """Step 2: least squares over the three speeds, in force units (rows of M Ap, M Bp).

    Uses the dynamic rows (u..r) and the columns u..theta of A and the surface columns of B
    (the 10 and 5 kt tables have no fairwater column).
    """
    rows, rhs = [], []
    cols = list(range(8))
    for s in SPEEDS:
        tm = thesis_model(s)
        bcols = [0, 1, 2] if s == 20.0 else [0, 2]
        rhs.append(
            np.concatenate(
                [
                    (M6 @ (tm.A[:6] - basis.J0[s][:6]))[:, cols].ravel(),
                    (M6 @ (tm.B[:6] - basis.B0[s][:6]))[:, bcols].ravel(),
                ]
            )
        )
        rows.append(
            np.array(
                [
                    np.concatenate([(M6 @ J[:6])[:, cols].ravel(), (M6 @ Bj[:6])[:, bcols].ravel()])
                    for J, Bj in zip(basis.Ji[s], basis.Bi[s])
                ]
            ).T
        )
    theta, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    return theta


def _pz_sv_residuals(basis, theta, refs):
    out = []
    for s in SPEEDS:
        A, B = basis.matrices(theta, s)
        C = thesis_model(s).C
        p = np.linalg.eigvals(A)
        z = transmission_zeros(A, B[:, [0, 2]], C)
        _, ep = match_errors(p, THESIS_POLES[s])
        _, ez = match_errors(z, THESIS_ZEROS[s]) if len(z) == len(THESIS_ZEROS[s]) else (None, np.ones(6))
        w = 1.0 if s == 20.0 else 0.5
        nz = np.abs(THESIS_POLES[s]) > 1e-6
        out.append(w * ep[nz] / 0.05)
        out.append(w * ez / 0.05)
        sv = sv_db(A, B[:, [0, 2]], C)
        out.append((sv - refs[s]).ravel() / 3.0 * 0.5)
    return np.concatenate(out)


def refine(basis, theta_ls, refs, reg=0.02):
    """Step 3: adjust the linear set to the printed poles/zeros and thesis singular values."""

    def res(y):
        th = theta_ls * (1.0 + y)
        return np.concatenate([_pz_sv_residuals(basis, th, refs), reg * y / 0.01])

    sol = optimize.least_squares(res, np.zeros(len(theta_ls)), diff_step=1e-4, max_nfev=400)
    return theta_ls * (1.0 + sol.x), sol


# ------------------------------------------------------------------------------------------
def anchor_runs(plant, dt=0.1, duration=100.0):
    """The section 2.3.6 open-loop runs at the thesis 20 kt trim (u0 = 33.33 ft/s).

    Returns dict with the nonlinear and corrected-linear psi (deg) and z (ft) histories.
    """
    from .integrate import simulate
    from .plant import LinearPlant

    spd = fps_to_kt(THESIS_U0_FPS[20.0])
    lin = LinearPlant(thesis_model(20.0))
    tr = plant.trim(spd)
    trl = lin.trim(20.0)
    out = {}
    for name, d in (("rudder", np.radians([0.0, 0.0, 2.0])), ("sternplane", np.radians([2.0, 0.0, 0.0]))):
        tn = simulate(plant, tr.x, tr.delta + d, duration, dt)
        tl = simulate(lin, trl.x, trl.delta + d, duration, dt)
        out[name] = {
            "t": tn.t,
            "psi_deg": np.degrees(tn.x[:, 8] - tr.x[8]),
            "z_ft": tn.x[:, 9] - tr.x[9],
            "lin_psi_deg": np.degrees(tl.x[:, 8] - trl.x[8]),
            "lin_z_ft": tl.x[:, 9] - trl.x[9],
        }
    return out


def anchor_figures(runs):
    """Figures of the anchors: 100 s values and the largest 0..30 s linear-nonlinear differences."""
    r, s = runs["rudder"], runs["sternplane"]
    k30 = r["t"] <= 30.0 + 1e-9
    return {
        "rudder_psi_deg": float(r["psi_deg"][-1]),
        "rudder_z_ft": float(r["z_ft"][-1]),
        "sternplane_z_ft": float(s["z_ft"][-1]),
        "sternplane_psi_deg": float(s["psi_deg"][-1]),
        "lin_rudder_psi_deg": float(r["lin_psi_deg"][-1]),
        "lin_rudder_z_ft": float(r["lin_z_ft"][-1]),
        "lin_sternplane_z_ft": float(s["lin_z_ft"][-1]),
        "d30_rudder_psi_deg": float(np.max(np.abs(r["psi_deg"][k30] - r["lin_psi_deg"][k30]))),
        "d30_rudder_z_ft": float(np.max(np.abs(r["z_ft"][k30] - r["lin_z_ft"][k30]))),
        "d30_sternplane_psi_deg": float(np.max(np.abs(s["psi_deg"][k30] - s["lin_psi_deg"][k30]))),
        "d30_sternplane_z_ft": float(np.max(np.abs(s["z_ft"][k30] - s["lin_z_ft"][k30]))),
    }


def calibrate(values, st, knobs, x0, vortex=False, log=print):
    """Step 5: least squares of the three anchors (relative) over ``knobs`` (three names)."""
    from .plant import NonlinearPlant

    def figs(y):
        vals = dict(values, **{k: float(v) for k, v in zip(knobs, y)})
        pl = NonlinearPlant(_vehicle_from_values(vals, st), vortex=vortex)
        return anchor_figures(anchor_runs(pl))

    def res(y):
        f = figs(y)
        r = [(f[k] - v) / abs(v) for k, v in ANCHORS.items()]
        r += [
            max(0.0, f["d30_rudder_psi_deg"] - 1.5) / 1.5,
            max(0.0, f["d30_rudder_z_ft"] - 1.0),
            max(0.0, f["d30_sternplane_z_ft"] - 1.0),
        ]
        log(
            "  calib "
            + " ".join(f"{k}={v:.5g}" for k, v in zip(knobs, y))
            + " -> "
            + " ".join(f"{k}={f[k]:.2f}" for k in ANCHORS)
            + f" |r|={np.linalg.norm(r):.4f}"
        )
        return np.array(r)

    sol = optimize.least_squares(
        res,
        np.array(x0, float),
        x_scale=np.abs(np.array(x0, float)) + 1e-4,
        diff_step=1e-3,
        max_nfev=60,
        xtol=1e-6,
        ftol=1e-8,
    )
    return dict(zip(knobs, sol.x)), figs(sol.x), sol


# ------------------------------------------------------------------------------------------
def thesis_sv_refs():
    """Singular values (dB) of the corrected thesis models (sternplane, rudder -> psi, z)."""
    out = {}
    for s in SPEEDS:
        tm = thesis_model(s)
        out[s] = sv_db(tm.A, tm.B[:, [0, 2]], tm.C)
    return out


def identify(vortex=False, calibrate_nonlinear=True, log=print):
    """Run steps 1-5; return the YAML document (dict) of the identified vehicle."""
    t0 = time.time()
    suboff, nps = _load(SUBOFF), _load(NPS)
    mass, mres, ratios = mass_properties(suboff, nps)
    log(f"step 1: mass matrix solved, ratio residual {mres:.2e}; zG={mass['zG_ft']['value']:.4f} ft")
    st, x_sail, _ = stations(suboff)
    st_num = {k: v for k, v in st.items() if k != "source"}
    priors, s_scale, mvv_prior = nonlinear_priors(nps, mass["m"]["value"])
    base = {k: v["value"] for k, v in mass.items()}
    base.update({k: v["value"] for k, v in priors.items()})
    base.update({"x_sail_over_L": x_sail, "x_vortex_end_over_L": -0.25, "b1": 0.0})
    basis = _LinearBasis(base, st_num)
    M6 = _vehicle_from_values(base, st_num).mass_matrix()
    theta_ls = fit_linear(basis, M6)
    refs = thesis_sv_refs()
    log("step 2: least squares " + " ".join(f"{k}={v:.5g}" for k, v in zip(FITTED_LINEAR, theta_ls)))
    theta, sol = refine(basis, theta_ls, refs)
    log(
        f"step 3: refined (cost {sol.cost:.4g}, {sol.nfev} evaluations); changes "
        + " ".join(f"{k}:{(b / a - 1) * 100:+.1f}%" for k, a, b in zip(FITTED_LINEAR, theta_ls, theta) if a)
    )
    lin = dict(zip(FITTED_LINEAR, theta))
    values = dict(base, **lin)
    values["c1"] = -lin["a1"]
    # calibration
    if vortex:
        knobs, x0 = ("Cdy", "Cdz", "Cv"), (0.5, 0.6, 0.05)
        values["Mvv"] = 0.0
    else:
        knobs, x0 = ("Cdy", "Cdz", "Mvv"), (0.5, 0.6, 0.005)
        values["Cv"] = 0.0
    if calibrate_nonlinear:
        cal, figs, _ = calibrate(values, st_num, knobs, x0, vortex=vortex, log=log)
    else:
        cal, figs = dict(zip(knobs, x0)), None
    cal = {k: float(v) for k, v in cal.items()}
    values.update(cal)
    log(f"step 5: calibrated {cal}; anchors {figs}; {time.time() - t0:.0f} s")
    return _document(values, mass, priors, lin, theta_ls, cal, figs, st, ratios, s_scale, mvv_prior, vortex)


def _document(values, mass, priors, lin, theta_ls, cal, figs, st, ratios, s_scale, mvv_prior, vortex):
    lsrc = (
        "identified (identify.py steps 2-3): least squares of M Ap, M Bp over the corrected thesis "
        "models at 5/10/20 kt (Tables C.2, D.1, E.1 with OCR-CORRECTIONS.md), refined to Tables 2.2, "
        "2.3, D.2, E.2 poles/zeros and the thesis models' singular values; plain LS value {ls:.6g}"
    )
    linear = {
        k: _entry(v, lsrc.format(ls=a)) for (k, v), a in zip(lin.items(), theta_ls) if k not in ("a1", "BG_ft", "Keta")
    }
    doc = {
        "name": "Milliken (1984) thesis vehicle, project identification" + (" (vortex memory on)" if vortex else ""),
        "meta": {
            "description": (
                "Nonlinear Gertler-Hagen model whose linearization reproduces the corrected thesis "
                "models at 5/10/20 kt and whose open-loop 100 s responses at 20 kt meet the "
                "section 2.3.6 anchors. Regenerate with `python -m sub_sim.identify"
                + (" --vortex" if vortex else "")
                + "`."
            ),
            "calibrated": sorted(cal),
            "anchor_figures_at_identification": figs,
            "mass_ratio_targets": {k: float(v) for k, v in ratios.items()},
            "nps_scale_m_over_m_nps": s_scale,
            "vortex": bool(vortex),
        },
        "constants": {
            "rho_slug_ft3": _entry(RHO, "sea water, 1025.9 kg/m^3 (assumption)"),
            "g_fps2": _entry(G, "standard gravity"),
            "L_ft": _entry(L_FT, "assumption (MODELING-NOTES.md 5.2): the L at which identified Yv', Nr' match SUBOFF"),
        },
        "mass": {k: mass[k] for k in ("m", "Ix", "Iy", "Iz", "zG_ft")},
        "added_mass": {k: v for k, v in mass.items() if k not in ("m", "Ix", "Iy", "Iz", "zG_ft")},
        "linear": linear,
        "propulsion": {
            "a1": _entry(
                lin["a1"], lsrc.format(ls=theta_ls[FITTED_LINEAR.index("a1")]) + "; a1 = A(u,u)(m-Xudot)/(rho L^2 u0)"
            ),
            "b1": _entry(
                0.0,
                "assumption: thrust independent of eta at constant shaft speed (b1 is not "
                "identifiable from the linear models; only b1 + 2 a1 is)",
            ),
            "c1": _entry(-lin["a1"], "equilibrium at eta = 1: a1 + b1 + c1 = 0"),
            "Keta": _entry(
                lin["Keta"],
                lsrc.format(ls=theta_ls[FITTED_LINEAR.index("Keta")])
                + "; propeller torque, from the u column of the roll row",
            ),
        },
        "hydrostatics": None,
        "nonlinear": dict(
            priors,
            Mvv=_entry(
                values["Mvv"],
                (
                    f"calibrated (identify.py step 5) to the section 2.3.6 anchors; NPS prior {mvv_prior:.4g} "
                    "(opposite sign) rejected"
                )
                if "Mvv" in cal
                else "zero: the vortex memory carries the dive-in-turn moment",
            ),
        ),
        "crossflow": {
            "Cdy": _entry(
                values["Cdy"],
                "calibrated (identify.py step 5) to the section 2.3.6 anchors; start 0.5 (NPS AUV II Cdy)",
            ),
            "Cdz": _entry(
                values["Cdz"],
                "calibrated (identify.py step 5) to the section 2.3.6 anchors; start 0.6 (NPS AUV II Cdz)",
            ),
        },
        "vortex": {
            "Cv": _entry(
                values["Cv"],
                "calibrated (identify.py --vortex step 5) to the anchors"
                if vortex
                else "zero: this file is calibrated without the vortex memory (NonlinearPlant(vortex=True) "
                "loads thesis_vehicle_vortex.yaml)",
            ),
            "x_sail_over_L": _entry(values["x_sail_over_L"], "SUBOFF sail mid-chord (Roddy 1990 Table 1 geometry)"),
            "x_vortex_end_over_L": _entry(-0.25, "assumption: the sail vortex acts on the stations aft of x = -L/4"),
        },
        "stations": st,
    }
    doc.pop("hydrostatics")
    doc["mass"]["BG_ft"] = _entry(
        lin["BG_ft"], lsrc.format(ls=theta_ls[FITTED_LINEAR.index("BG_ft")]) + "; from A(p,phi) and A(q,theta)"
    )
    return doc


def write(doc, path):
    """Write the identified vehicle YAML."""
    with open(path, "w") as fh:
        fh.write("# Generated by `python -m sub_sim.identify` (sub_sim/identify.py); do not edit by hand.\n")
        fh.write("# Gertler-Hagen prime coefficients on L; every number carries its provenance.\n")
        yaml.safe_dump(doc, fh, sort_keys=False, width=110)


def main(argv=None):
    """Command line: ``python -m sub_sim.identify [--vortex] [--output PATH] [--no-calibration]``."""
    ap = argparse.ArgumentParser(prog="sub-sim identify", description=__doc__.splitlines()[0])
    ap.add_argument("--vortex", action="store_true", help="calibrate the vortex-memory variant")
    ap.add_argument("--output", type=Path, default=None, help="output YAML (default config/vehicle/...)")
    ap.add_argument(
        "--no-calibration", action="store_true", help="skip step 5 (keeps the starting values of the three scalars)"
    )
    a = ap.parse_args(argv)
    out = a.output or CONFIG_DIR / ("thesis_vehicle_vortex.yaml" if a.vortex else "thesis_vehicle.yaml")
    doc = identify(vortex=a.vortex, calibrate_nonlinear=not a.no_calibration)
    write(doc, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
