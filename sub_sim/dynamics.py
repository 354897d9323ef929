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

__all__ = [
    "N_BASE_STATES",
    "IDX_SHAFT",
    "IDX_VORTEX",
    "make_derivatives",
    "make_fleet_derivatives",
    "fleet_coefficients",
    "hydro_terms",
]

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


#: Coefficient groups of :func:`_groups`, in the order :func:`_rhs` unpacks them.
_GROUP_NAMES = (
    "kX2 kX3 kX4 a1 b1 c1 Xvv Xww Xvr Xwq Xqq Xrr Xdsds Xdrdr Xdbdb Yv Ydr Yp Yr "
    "Zw Zds Zdb Zvv Zq Zvr Zrr Kv Kdr Keta Kp Kr Mw Mds Mdb Mvv Mq Mvr Mrr Nv Ndr Np Nr "
    "m zg BGW Ix Iy Iz a00 a01 a02 a10 a11 a12 a20 a21 a22 b00 b01 b02 b10 b11 b12 b20 b21 b22"
).split()


def _groups(c, Minv):
    """The dimensional coefficient groups of the equations of motion.

    ``c`` maps coefficient names to floats (one vehicle) or to (N,) arrays (N vehicles,
    :func:`make_fleet_derivatives`); ``Minv`` is the inverse mass matrix (6, 6) or (N, 6, 6).
    The same arithmetic serves both, so one vehicle and N vehicles get the same numbers.
    """
    h = 0.5 * c["rho_slug_ft3"]
    L = c["L_ft"]
    L2, L3, L4, L5 = L**2, L**3, L**4, L**5
    m = c["m"] * h * L**3
    W = m * c["g_fps2"]
    f5 = h * L5
    g = {
        "kX2": h * L2,
        "kX3": h * L3,
        "kX4": h * L4,
        "m": m,
        "zg": c["zG_ft"],
        "BGW": c["BG_ft"] * W,
        "Ix": f5 * c["Ix"],
        "Iy": f5 * c["Iy"],
        "Iz": f5 * c["Iz"],
    }
    for k in ("a1", "b1", "c1", "Xvv", "Xww", "Xvr", "Xwq", "Xqq", "Xrr", "Xdsds", "Xdrdr", "Xdbdb"):
        g[k] = c[k]
    powers = {
        2: ("Yv", "Ydr", "Zw", "Zds", "Zdb", "Zvv"),
        3: ("Yp", "Yr", "Zq", "Zvr", "Kv", "Kdr", "Keta", "Mw", "Mds", "Mdb", "Mvv", "Nv", "Ndr"),
        4: ("Zrr", "Kp", "Kr", "Mq", "Mvr", "Np", "Nr"),
        5: ("Mrr",),
    }
    for pw, names in powers.items():
        for k in names:
            g[k] = h * L**pw * c[k]
    Minv = np.asarray(Minv, dtype=float)
    lon = (0, 2, 4)
    lat = (1, 3, 5)
    for i in lon:
        for j in lat:
            if np.any(np.abs(Minv[..., i, j]) > 1e-12 * np.abs(Minv[..., i, i])):
                raise ValueError("mass matrix couples the longitudinal and lateral planes")
    scalar = Minv.ndim == 2
    for r, i in enumerate(lon):
        for s, j in enumerate(lon):
            g[f"a{r}{s}"] = float(Minv[i, j]) if scalar else Minv[:, i, j].copy()
    for r, i in enumerate(lat):
        for s, j in enumerate(lat):
            g[f"b{r}{s}"] = float(Minv[i, j]) if scalar else Minv[:, i, j].copy()
    return tuple(g[k] for k in _GROUP_NAMES)


def _stations(c, stations):
    """Crossflow strips ``[(x_ft, k_y, k_z)]`` and the vortex strips ``[(x_ft, k_v)]``, the
    sail and vortex-end stations (ft); floats, or (N,) arrays where ``c`` holds arrays."""
    h = 0.5 * c["rho_slug_ft3"]
    L = c["L_ft"]
    xs = [L * v for v in stations["x_over_L"]]
    wD = [L * L * d * w for d, w in zip(stations["D_over_L"], stations["dx_over_L"])]
    wH = [L * L * d * w for d, w in zip(stations["H_over_L"], stations["dx_over_L"])]
    cy = h * c["Cdy"]
    cz = h * c["Cdz"]
    strips = list(zip(xs, [cy * v for v in wH], [cz * v for v in wD]))
    x_sail = L * c["x_sail_over_L"]
    x_vend = L * c["x_vortex_end_over_L"]
    hv = h * L * c["Cv"]
    vst = [(x, hv * L * w) for x, w, xr in zip(xs, stations["dx_over_L"], stations["x_over_L"]) if xr <= _vortex_end(c)]
    return strips, vst, x_sail, x_sail - x_vend


def _vortex_end(c):
    """The vortex-end station over L (a float: the vortex strips are chosen by it)."""
    v = np.asarray(c["x_vortex_end_over_L"], dtype=float)
    if v.ndim and not np.all(v == v.flat[0]):
        raise ValueError("x_vortex_end_over_L must be the same for every vehicle of a fleet")
    return float(v.flat[0]) if v.ndim else float(v)


def _rhs(G, strips, vst, x_sail, lag_len, xl, ds, db, dr, vortex, sin, cos, sqrt):
    """The equations of motion: the list of the n state derivatives (x, y rates without the current).

    ``xl`` are the state components (floats, or (N,) arrays), ``G`` the groups of
    :func:`_groups`; ``sin, cos, sqrt`` from :mod:`math` or numpy.
    """
    (
        kX2, kX3, kX4, a1, b1, c1, Xvv, Xww, Xvr, Xwq, Xqq, Xrr, Xdsds, Xdrdr, Xdbdb, Yv, Ydr, Yp, Yr,
        Zw, Zds, Zdb, Zvv, Zq, Zvr, Zrr, Kv, Kdr, Keta, Kp, Kr, Mw, Mds, Mdb, Mvv, Mq, Mvr, Mrr, Nv, Ndr, Np, Nr,
        m, zg, BGW, Ix, Iy, Iz, a00, a01, a02, a10, a11, a12, a20, a21, a22, b00, b01, b02, b10, b11, b12, b20,
        b21, b22,
    ) = G  # fmt: skip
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
    for xi, ky, kz in strips:
        vx = v + xi * r
        wx = w - xi * q
        U = sqrt(vx * vx + wx * wx)
        fy = ky * vx * U
        fz = kz * wx * U
        Y -= fy
        N -= xi * fy
        Z -= fz
        Mm += xi * fz
    if vortex:
        s = xl[IDX_VORTEX]
        for xi, kv in vst:
            fz = kv * (v + xi * r) * s
            Z += fz
            Mm -= xi * fz
    d0 = a00 * X + a01 * Z + a02 * Mm
    d2 = a10 * X + a11 * Z + a12 * Mm
    d4 = a20 * X + a21 * Z + a22 * Mm
    d1 = b00 * Y + b01 * K + b02 * N
    d3 = b10 * Y + b11 * K + b12 * N
    d5 = b20 * Y + b21 * K + b22 * N
    # exact Euler kinematics (Appendix A)
    a = q * sph + r * cph
    d6 = p + a * sth / cth
    d7 = q * cph - r * sph
    d8 = a / cth
    sps, cps = sin(psi), cos(psi)
    d9 = -u * sth + v * cth * sph + w * cth * cph
    d10 = u * cps * cth + v * (cps * sth * sph - sps * cph) + w * (cps * sth * cph + sps * sph)
    d11 = u * sps * cth + v * (sps * sth * sph + cps * cph) + w * (sps * sth * cph - cps * sph)
    out = [d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11, 0.0 * u]
    if vortex:
        out.append((v + x_sail * r - s) * u / lag_len)
    return out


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
    G = _groups(c, np.linalg.inv(vehicle.mass_matrix()))
    strips, vst, x_sail, lag_len = _stations(c, vehicle.stations)
    n = N_BASE_STATES + (1 if vortex else 0)
    env = environment if (environment is not None and environment.has_current) else None
    sin, cos, sqrt = math.sin, math.cos, math.sqrt
    array = np.array

    def f(t, x, delta):
        xl, ds, db, dr = _check(t, x, delta, n)
        if abs(math.cos(xl[7])) < 1e-9:
            raise ValueError(
                f"Euler kinematics singular at theta={math.degrees(xl[7]):.6g} deg (allowed |theta| < 90 deg)"
            )
        out = array(_rhs(G, strips, vst, x_sail, lag_len, xl, ds, db, dr, vortex, sin, cos, sqrt))
        if env is not None:
            cn, ce = env.current(t)
            out[10] += cn
            out[11] += ce
        return out

    f.n_states = n
    return f


def fleet_coefficients(vehicles):
    """The coefficients of N vehicles as (N,) arrays by name, and their inverse mass matrices (N, 6, 6).

    The vehicles must share the crossflow stations (the quadrature); the coefficients may differ.
    """
    vehicles = list(vehicles)
    if not vehicles:
        raise ValueError("a fleet needs at least one vehicle")
    st0 = vehicles[0].stations
    for v in vehicles[1:]:
        if v.stations != st0:
            raise ValueError(f"vehicle {v.name!r} has other crossflow stations than {vehicles[0].name!r}")
    c = {k: np.array([v.c[k] for v in vehicles], dtype=float) for k in vehicles[0].c}
    Minv = np.linalg.inv(np.array([v.mass_matrix() for v in vehicles]))
    return c, Minv, st0


def make_fleet_derivatives(vehicles, vortex=False, current_fps=None, drift_period_s=None):
    """The state derivatives of N vehicles at once: ``f(t, X (N, n), delta (N, 3)) -> (N, n)``.

    The same equations as :func:`make_derivatives` (one implementation, :func:`_rhs`) with every
    coefficient an (N,) array: one row of ``X`` evolves as that vehicle alone would.

    Parameters
    ----------
    vehicles : sequence of Vehicle
        One per row (e.g. :meth:`sub_sim.vehicle.Vehicle.with_coefficients` perturbations).
    vortex : bool
        Include the fairwater vortex-memory state.
    current_fps : (N, 2) array or None
        Per-vehicle current (north, east), ft/s (None: no current).
    drift_period_s : float or None
        Reversing-current period, s, common to all (:class:`sub_sim.environment.Environment`).
    """
    c, Minv, stations = fleet_coefficients(vehicles)
    nv = len(c["L_ft"])
    G = _groups(c, Minv)
    strips, vst, x_sail, lag_len = _stations(c, stations)
    n = N_BASE_STATES + (1 if vortex else 0)
    cur = None
    if current_fps is not None:
        cur = np.asarray(current_fps, dtype=float).reshape(nv, 2)
        if not np.any(cur):
            cur = None
    period = None if drift_period_s is None else float(drift_period_s)

    def f(t, x, delta):
        x = np.asarray(x, dtype=float)
        d = np.asarray(delta, dtype=float)
        if x.shape != (nv, n) or d.shape != (nv, 3):
            raise ValueError(f"fleet state must be ({nv}, {n}) and delta ({nv}, 3), got {x.shape}, {d.shape}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(d))):
            bad = sorted(
                set(np.flatnonzero(~np.all(np.isfinite(x), axis=1)).tolist())
                | set(np.flatnonzero(~np.all(np.isfinite(d), axis=1)).tolist())
            )
            raise ValueError(f"non-finite state or deflection at t={t} s for vehicles {bad[:10]} (must be finite)")
        if np.any(np.abs(d) > 1.5708):
            raise ValueError("surface deflection outside [-pi/2, pi/2]")
        if not np.all(x[:, 0] > 0.0):
            raise ValueError(
                f"forward speed u <= 0 at t={t} s for vehicles {np.flatnonzero(x[:, 0] <= 0)[:10].tolist()}"
            )
        xl = list(np.ascontiguousarray(x.T))
        if np.any(np.abs(np.cos(xl[7])) < 1e-9):
            raise ValueError("Euler kinematics singular (allowed |theta| < 90 deg)")
        out = np.stack(
            _rhs(G, strips, vst, x_sail, lag_len, xl, d[:, 0], d[:, 1], d[:, 2], vortex, np.sin, np.cos, np.sqrt),
            axis=1,
        )
        if cur is not None:
            k = 1.0 if period is None else math.cos(2.0 * math.pi * t / period)
            out[:, 10] += cur[:, 0] * k
            out[:, 11] += cur[:, 1] * k
        return out

    f.n_states = n
    f.n_vehicles = nv
    return f


def hydro_terms():
    """Names of the scalar coefficients the dynamics reads (see :data:`sub_sim.vehicle.REQUIRED`)."""
    from .vehicle import REQUIRED

    return REQUIRED
