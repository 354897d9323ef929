"""Nonlinear six-degree-of-freedom equations of motion (Milliken 1984, Appendix A).

Gertler-Hagen (NSRDC 2510) form ``M nu_dot = f(nu, eta, attitude, delta)`` with:

* rigid-body terms of Appendix A (origin on the centre-line, x_G = y_G = 0, centre of gravity
  ``zG_ft`` below the origin, products of inertia zero);
* the linear hydrodynamic terms (Y_v u v, Y_r u r, ..., Z_ds u^2 ds) in the prime system on L;
* second-order terms X_vv, X_ww, X_vr, X_wq, X_qq, X_rr, X_dd, Z_vv, Z_vr, Z_rr, M_vv, M_vr, M_rr;
* the crossflow-drag strip integrals Y_CRFL, Z_CRFL, M_CRFL, N_CRFL, with local crossflow
  ``v(x) = v + x r``, ``w(x) = w - x q`` on a fixed quadrature of hull stations;
* the ETA propulsion model at constant shaft speed, ``eta = u_c / u`` with u_c the speed the
  shaft speed gives in straight flight: ``PROPTH - DRAG = u^2 (c1 eta^2 + b1 eta + a1)`` and a
  propeller roll torque ``K_eta (eta - 1) u^2``;
* hydrostatics of a neutrally buoyant vehicle (W = B), metacentric height ``BG_ft``;
* optionally the fairwater (sail) vortex memory: the crossflow at the sail, lagged by the transit
  time to the afterbody (one first-order lag state), acting on the afterbody stations
  (Z_VTX, M_VTX of Appendix A).

State (thesis units): ``u v w`` ft/s, ``p q r`` rad/s, ``phi theta psi`` rad, ``z x y`` ft
(down, north, east), ``u_c`` ft/s (shaft-speed setting), [``v_fw`` ft/s, lagged sail crossflow].
Inputs ``delta = (sternplane, fairwater, rudder)`` rad.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["N_BASE_STATES", "IDX_SHAFT", "IDX_VORTEX", "make_derivatives", "hydro_terms"]

N_BASE_STATES = 13  #: u v w p q r phi theta psi z x y u_c
IDX_SHAFT = 12  #: index of the shaft-speed setting u_c, ft/s
IDX_VORTEX = 13  #: index of the lagged sail crossflow (vortex=True only), ft/s


def _check(t, x, delta, n):
    xl = x.tolist() if isinstance(x, np.ndarray) else list(x)
    if len(xl) != n:
        raise ValueError(f"state must have {n} entries, got {len(xl)}")
    if not math.isfinite(sum(xl)):
        bad = [i for i, v in enumerate(xl) if not math.isfinite(v)]
        raise ValueError(
            f"non-finite state at t={t} s, indices {bad}: {[xl[i] for i in bad]} (every state must be a finite number)"
        )
    try:
        ds, db, dr = (float(d) for d in delta)
    except (TypeError, ValueError):
        raise ValueError(f"delta must be 3 numbers (sternplane, fairwater, rudder) rad, got {delta!r}") from None
    if not (math.isfinite(ds) and math.isfinite(db) and math.isfinite(dr)):
        raise ValueError(
            f"non-finite surface deflection at t={t} s: delta={delta!r} rad (allowed: finite, |delta| <= pi/2)"
        )
    if not (abs(ds) <= 1.5708 and abs(db) <= 1.5708 and abs(dr) <= 1.5708):
        raise ValueError(f"surface deflection delta={delta!r} rad is outside [-pi/2, pi/2]")
    if not xl[0] > 0.0:
        raise ValueError(f"forward speed u={xl[0]!r} ft/s at t={t} s; the model needs u > 0")
    return xl, ds, db, dr


def make_derivatives(vehicle, vortex=False, environment=None):
    """Build the fast state-derivative function of a vehicle.

    Parameters
    ----------
    vehicle : sub_sim.vehicle.Vehicle
    vortex : bool
        Include the fairwater vortex-memory state and forces.
    environment : sub_sim.environment.Environment or None
        Current (moves x, y only; see :mod:`sub_sim.environment`).

    Returns
    -------
    f : callable
        ``f(t, x, delta) -> xdot`` (ndarray), x of length 13 (14 with vortex).
    """
    c = vehicle.c
    h = vehicle.half_rho
    L = vehicle.L
    L2, L3, L4, L5 = L**2, L**3, L**4, L**5
    m = vehicle.mass_slug
    W = vehicle.weight_lbf
    zg = c["zG_ft"]
    BGW = c["BG_ft"] * W
    f5 = h * L5
    Ix, Iy, Iz = f5 * c["Ix"], f5 * c["Iy"], f5 * c["Iz"]
    Minv = np.linalg.inv(vehicle.mass_matrix())
    lon = (0, 2, 4)
    lat = (1, 3, 5)
    Ml = [[float(Minv[i, j]) for j in lon] for i in lon]
    Mt = [[float(Minv[i, j]) for j in lat] for i in lat]
    for i in lon:
        for j in lat:
            if abs(Minv[i, j]) > 1e-12 * abs(Minv[i, i]):
                raise ValueError("mass matrix couples the longitudinal and lateral planes")
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = Ml
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = Mt
    # dimensional coefficient groups
    kX2, kX3, kX4 = h * L2, h * L3, h * L4
    a1, b1, c1 = c["a1"], c["b1"], c["c1"]
    Xvv, Xww, Xvr, Xwq = c["Xvv"], c["Xww"], c["Xvr"], c["Xwq"]
    Xqq, Xrr = c["Xqq"], c["Xrr"]
    Xdsds, Xdrdr, Xdbdb = c["Xdsds"], c["Xdrdr"], c["Xdbdb"]
    Yv, Ydr = h * L2 * c["Yv"], h * L2 * c["Ydr"]
    Yp, Yr = h * L3 * c["Yp"], h * L3 * c["Yr"]
    Zw, Zds, Zdb, Zvv = h * L2 * c["Zw"], h * L2 * c["Zds"], h * L2 * c["Zdb"], h * L2 * c["Zvv"]
    Zq, Zvr, Zrr = h * L3 * c["Zq"], h * L3 * c["Zvr"], h * L4 * c["Zrr"]
    Kv, Kdr, Keta = h * L3 * c["Kv"], h * L3 * c["Kdr"], h * L3 * c["Keta"]
    Kp, Kr = h * L4 * c["Kp"], h * L4 * c["Kr"]
    Mw, Mds, Mdb, Mvv = h * L3 * c["Mw"], h * L3 * c["Mds"], h * L3 * c["Mdb"], h * L3 * c["Mvv"]
    Mq, Mvr, Mrr = h * L4 * c["Mq"], h * L4 * c["Mvr"], h * L5 * c["Mrr"]
    Nv, Ndr = h * L3 * c["Nv"], h * L3 * c["Ndr"]
    Np, Nr = h * L4 * c["Np"], h * L4 * c["Nr"]
    st = vehicle.stations
    xs = [L * v for v in st["x_over_L"]]
    wD = [L * L * d * w for d, w in zip(st["D_over_L"], st["dx_over_L"])]
    wH = [L * L * d * w for d, w in zip(st["H_over_L"], st["dx_over_L"])]
    cy = h * c["Cdy"]
    cz = h * c["Cdz"]
    stations = list(zip(xs, [cy * v for v in wH], [cz * v for v in wD]))
    # vortex memory
    x_sail = L * c["x_sail_over_L"]
    x_vend = L * c["x_vortex_end_over_L"]
    lag_len = x_sail - x_vend
    hv = h * L * c["Cv"]
    vst = [(x, hv * L * w) for x, w in zip(xs, st["dx_over_L"]) if x <= x_vend]
    n = N_BASE_STATES + (1 if vortex else 0)
    env = environment if (environment is not None and environment.has_current) else None
    sin, cos, sqrt = math.sin, math.cos, math.sqrt
    empty = np.empty

    def f(t, x, delta):
        xl, ds, db, dr = _check(t, x, delta, n)
        u, v, w, p, q, r, phi, theta, psi = xl[:9]
        uc = xl[12]
        u2 = u * u
        # surge: propulsion (ETA, constant shaft speed), second-order terms, rigid body
        X = (
            kX2
            * (
                a1 * u2
                + b1 * uc * u
                + c1 * uc * uc
                + Xvv * v * v
                + Xww * w * w
                + u2 * (Xdsds * ds * ds + Xdrdr * dr * dr + Xdbdb * db * db)
            )
            + kX3 * (Xvr * v * r + Xwq * w * q)
            + kX4 * (Xqq * q * q + Xrr * r * r)
            + m * (r * v - q * w - zg * p * r)
        )
        Y = Yv * u * v + Ydr * u2 * dr + Yp * u * p + Yr * u * r + m * (p * w - u * r - zg * q * r)
        Z = (
            Zw * u * w
            + Zds * u2 * ds
            + Zdb * u2 * db
            + Zvv * v * v
            + Zq * u * q
            + Zvr * v * r
            + Zrr * r * r
            + m * (u * q - v * p + zg * (p * p + q * q))
        )
        sph, cph = sin(phi), cos(phi)
        sth, cth = sin(theta), cos(theta)
        K = (
            Kv * u * v
            + Kdr * u2 * dr
            + Keta * (uc * u - u2)
            + Kp * u * p
            + Kr * u * r
            - BGW * cth * sph
            + (Iy - Iz) * q * r
            + m * zg * (u * r - w * p)
        )
        Mm = (
            Mw * u * w
            + Mds * u2 * ds
            + Mdb * u2 * db
            + Mvv * v * v
            + Mq * u * q
            + Mvr * v * r
            + Mrr * r * r
            - BGW * sth
            + (Iz - Ix) * r * p
            - m * zg * (w * q - v * r)
        )
        N = Nv * u * v + Ndr * u2 * dr + Np * u * p + Nr * u * r + (Ix - Iy) * p * q
        # crossflow drag strip integrals
        for xi, ky, kz in stations:
            vx = v + xi * r
            wx = w - xi * q
            U = sqrt(vx * vx + wx * wx)
            fy = ky * vx * U
            fz = kz * wx * U
            Y -= fy
            N -= xi * fy
            Z -= fz
            Mm += xi * fz
        out = empty(n)
        if vortex:
            s = xl[IDX_VORTEX]
            for xi, kv in vst:
                fz = kv * (v + xi * r) * s
                Z += fz
                Mm -= xi * fz
            out[IDX_VORTEX] = (v + x_sail * r - s) * u / lag_len
        out[0] = a00 * X + a01 * Z + a02 * Mm
        out[2] = a10 * X + a11 * Z + a12 * Mm
        out[4] = a20 * X + a21 * Z + a22 * Mm
        out[1] = b00 * Y + b01 * K + b02 * N
        out[3] = b10 * Y + b11 * K + b12 * N
        out[5] = b20 * Y + b21 * K + b22 * N
        # exact Euler kinematics (Appendix A)
        if abs(cth) < 1e-9:
            raise ValueError(
                f"Euler kinematics singular at theta={math.degrees(theta):.6g} deg (allowed |theta| < 90 deg)"
            )
        a = q * sph + r * cph
        out[6] = p + a * sth / cth
        out[7] = q * cph - r * sph
        out[8] = a / cth
        sps, cps = sin(psi), cos(psi)
        out[9] = -u * sth + v * cth * sph + w * cth * cph
        out[10] = u * cps * cth + v * (cps * sth * sph - sps * cph) + w * (cps * sth * cph + sps * sph)
        out[11] = u * sps * cth + v * (sps * sth * sph + cps * cph) + w * (sps * sth * cph - cps * sph)
        if env is not None:
            cn, ce = env.current(t)
            out[10] += cn
            out[11] += ce
        out[12] = 0.0
        return out

    f.n_states = n
    return f


def hydro_terms():
    """Names of the scalar coefficients the dynamics reads (see :data:`sub_sim.vehicle.REQUIRED`)."""
    from .vehicle import REQUIRED

    return REQUIRED
