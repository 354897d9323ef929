"""Frequency-domain analysis of LQG/LTR designs (Milliken 1984, sections 2.4, 3.4, 4.5-4.6).

Singular values of transfer matrices, loop crossovers, transmission zeros,
controllability / observability ranks and the MIMO gain and phase margins of
eqs. 3.8-3.13.  Frequencies are rad/s; singular values are plain ratios
(convert with ``20 log10`` for dB).  Frequency responses are evaluated by
python-control (:meth:`control.StateSpace.__call__`).

The loop transfer matrix is broken at the plant output (the error), as in the
thesis (eq. 4.27): ``T(s) = G(s) K_LQG(s)`` where ``G(s)`` is the augmented
plant, so ``T`` is the loop of Figure 4.5.
"""

from __future__ import annotations

import numpy as np
import control as ct
from scipy.optimize import brentq, minimize_scalar

from .ltr import compensator

__all__ = [
    "DEFAULT_OMEGA",
    "frequency_response",
    "singular_values",
    "plant_ss",
    "loop_ss",
    "fol_ss",
    "kf_ss",
    "return_difference_sv",
    "inverse_return_difference_sv",
    "additive_margins",
    "multiplicative_margins",
    "mimo_margins",
    "loop_margins",
    "crossovers",
    "transmission_zeros",
    "ranks",
    "closed_loop_poles",
    "design_summary",
]

#: Default frequency grid, rad/s: 1e-5 .. 1e2, 200 points per decade.
DEFAULT_OMEGA = np.logspace(-5, 2, 1401)


def frequency_response(sys, omega) -> np.ndarray:
    """Complex frequency response of ``sys`` at ``omega`` (rad/s), shape (n_omega, p, m)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    resp = np.asarray(sys(1j * omega), dtype=complex)
    if resp.ndim == 1:  # SISO system returns (n_omega,)
        resp = resp.reshape(1, 1, -1)
    return np.moveaxis(resp, -1, 0)


def singular_values(sys, omega=None) -> np.ndarray:
    """Singular values of ``sys(j omega)``, shape (n_omega, min(p, m)), largest first."""
    omega = DEFAULT_OMEGA if omega is None else omega
    return np.linalg.svd(frequency_response(sys, omega), compute_uv=False)


def plant_ss(A, B, C) -> ct.StateSpace:
    """``C (sI - A)^-1 B`` as a python-control system (eq. 2.10 / 4.23)."""
    A = np.asarray(A, float)
    return ct.ss(A, np.asarray(B, float), np.asarray(C, float), np.zeros((np.shape(C)[0], np.shape(B)[1])))


def loop_ss(A, B, C, G, H) -> ct.StateSpace:
    """Loop transfer matrix ``T(s) = G(s) K_LQG(s)`` (eq. 4.41), 2x2, from error to output."""
    return ct.series(compensator(A, B, C, G, H), plant_ss(A, B, C))


def fol_ss(A, C, L) -> ct.StateSpace:
    """Filter open loop ``G_FOL(s) = C (sI - A)^-1 L`` (eq. 4.29)."""
    return plant_ss(A, L, C)


def kf_ss(A, C, H) -> ct.StateSpace:
    """Kalman-filter loop ``G_KF(s) = C (sI - A)^-1 H`` (eq. 4.30)."""
    return plant_ss(A, H, C)


def return_difference_sv(loop, omega=None) -> np.ndarray:
    """Singular values of ``I + T(j omega)``, shape (n_omega, 2), largest first."""
    omega = DEFAULT_OMEGA if omega is None else omega
    T = frequency_response(loop, omega)
    return np.linalg.svd(np.eye(T.shape[1]) + T, compute_uv=False)


def inverse_return_difference_sv(loop, omega=None) -> np.ndarray:
    """Singular values of ``I + T^-1(j omega)``, shape (n_omega, 2), largest first."""
    omega = DEFAULT_OMEGA if omega is None else omega
    T = frequency_response(loop, omega)
    return np.linalg.svd(np.eye(T.shape[1]) + np.linalg.inv(T), compute_uv=False)


def _sigma_min_fun(loop, inverse):
    def fun(w):
        T = frequency_response(loop, [w])[0]
        M = np.eye(T.shape[0]) + (np.linalg.inv(T) if inverse else T)
        return float(np.linalg.svd(M, compute_uv=False)[-1])

    return fun


def additive_margins(alpha: float) -> dict:
    """Guaranteed margins from ``sigma_min[I + T] >= alpha`` (eqs. 3.8, 3.10, 3.11).

    Gain margin ``[1/(1+alpha), 1/(1-alpha)]`` (upper infinite when alpha >= 1) in dB;
    phase margin ``acos(1 - alpha^2/2)`` in degrees (180 when alpha >= 2).
    """
    a = float(alpha)
    lo = -20.0 * np.log10(1.0 + a)
    hi = float("inf") if a >= 1.0 else -20.0 * np.log10(1.0 - a)
    pm = 180.0 if a >= 2.0 else float(np.degrees(np.arccos(1.0 - a * a / 2.0)))
    return {"gm_db": [float(lo), float(hi)], "pm_deg": pm}


def multiplicative_margins(beta: float) -> dict:
    """Guaranteed margins from ``sigma_min[I + T^-1] >= beta`` (eqs. 3.9, 3.12, 3.13).

    Gain margin ``[1-beta, 1+beta]`` (lower -inf when beta >= 1) in dB; phase margin
    ``acos(1 - beta^2/2)`` in degrees (180 when beta >= 2).
    """
    b = float(beta)
    lo = float("-inf") if b >= 1.0 else 20.0 * np.log10(1.0 - b)
    hi = 20.0 * np.log10(1.0 + b)
    pm = 180.0 if b >= 2.0 else float(np.degrees(np.arccos(1.0 - b * b / 2.0)))
    return {"gm_db": [float(lo), float(hi)], "pm_deg": pm}


def mimo_margins(A, B, C, G, H, omega=None) -> dict:
    """MIMO gain and phase margins of the loop ``T = G(s) K(s)`` (eqs. 3.8-3.13).

    See :func:`loop_margins`; the loop is built by :func:`loop_ss` from the design.
    """
    return loop_margins(loop_ss(A, B, C, G, H), omega)


def loop_margins(loop, omega=None) -> dict:
    """MIMO gain and phase margins of a square loop transfer matrix ``T`` (eqs. 3.8-3.13).

    ``alpha`` is the minimum over frequency of ``sigma_min[I + T(jw)]`` (additive
    error) and ``beta`` that of ``sigma_min[I + T^-1(jw)]`` (multiplicative error);
    both minima are found on ``omega`` (default :data:`DEFAULT_OMEGA`) and refined
    between grid points.

    Returns
    -------
    dict
        ``additive_gm_db`` [lo, hi], ``additive_pm_deg``, ``multiplicative_gm_db`` [lo, hi],
        ``multiplicative_pm_deg``, ``alpha``, ``alpha_rad_s``, ``beta``, ``beta_rad_s``.
        Infinite gain margins are ``float('inf')`` / ``float('-inf')``.
    """
    omega = DEFAULT_OMEGA if omega is None else np.asarray(omega, float)
    rd = return_difference_sv(loop, omega)[:, -1]
    ird = inverse_return_difference_sv(loop, omega)[:, -1]
    alpha, w_a = _refine(loop, omega, rd, inverse=False)
    beta, w_b = _refine(loop, omega, ird, inverse=True)
    add = additive_margins(alpha)
    mul = multiplicative_margins(beta)
    return {
        "additive_gm_db": add["gm_db"],
        "additive_pm_deg": add["pm_deg"],
        "multiplicative_gm_db": mul["gm_db"],
        "multiplicative_pm_deg": mul["pm_deg"],
        "alpha": alpha,
        "alpha_rad_s": w_a,
        "beta": beta,
        "beta_rad_s": w_b,
    }


def _refine(loop, omega, values, inverse):
    k = int(np.argmin(values))
    best, w_best = float(values[k]), float(omega[k])
    if 0 < k < len(omega) - 1:
        fun = _sigma_min_fun(loop, inverse)
        res = minimize_scalar(
            lambda lw: fun(10.0**lw),
            method="bounded",
            bounds=(np.log10(omega[k - 1]), np.log10(omega[k + 1])),
            options={"xatol": 1e-8},
        )
        if res.fun < best:
            best, w_best = float(res.fun), float(10.0**res.x)
    return best, w_best


def crossovers(sys, omega=None) -> list:
    """Frequencies (rad/s) where each singular value of ``sys`` falls through 1 (0 dB).

    Returns one entry per singular value, largest first: the highest frequency at
    which that singular value crosses 1 from above, refined by root finding, or
    ``None`` when it never crosses on ``omega``.
    """
    omega = DEFAULT_OMEGA if omega is None else np.asarray(omega, float)
    sv = singular_values(sys, omega)
    out = []
    for i in range(sv.shape[1]):
        above = sv[:, i] >= 1.0
        idx = np.nonzero(above[:-1] & ~above[1:])[0]
        if idx.size == 0:
            out.append(None)
            continue
        k = int(idx[-1])

        def f(lw, i=i):
            return float(np.log(singular_values(sys, [10.0**lw])[0, i]))

        out.append(float(10.0 ** brentq(f, np.log10(omega[k]), np.log10(omega[k + 1]), xtol=1e-10)))
    return out


def transmission_zeros(A, B, C) -> np.ndarray:
    """Transmission zeros of ``(A, B, C, 0)``, rad/s, sorted by real part then imaginary part."""
    z = np.asarray(plant_ss(A, B, C).zeros(), dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


def ranks(A, B, C) -> dict:
    """Ranks of the controllability and observability matrices (eqs. 2.7, 2.8) and the order n."""
    A = np.asarray(A, float)
    return {
        "n": int(A.shape[0]),
        "controllability": int(np.linalg.matrix_rank(ct.ctrb(A, np.asarray(B, float)))),
        "observability": int(np.linalg.matrix_rank(ct.obsv(A, np.asarray(C, float)))),
    }


def closed_loop_poles(A, B, C, G, H) -> np.ndarray:
    """Poles of the compensated loop (eq. 4.8): eigenvalues of ``A - BG`` and ``A - HC``, rad/s."""
    A = np.asarray(A, float)
    ev = np.concatenate(
        [np.linalg.eigvals(A - np.asarray(B) @ np.asarray(G)), np.linalg.eigvals(A - np.asarray(H) @ np.asarray(C))]
    )
    return ev[np.lexsort((ev.imag, ev.real))]


def _sorted_eig(M):
    ev = np.linalg.eigvals(np.asarray(M, float))
    return ev[np.lexsort((ev.imag, ev.real))]


def design_summary(design, omega=None) -> dict:
    """Poles, zeros, ranks, crossovers and margins of a design, as plain data.

    Returns
    -------
    dict
        ``poles`` (augmented open loop), ``zeros``, ``ranks``, ``closed_loop_poles``,
        ``compensator_poles``, ``crossover_rad_s`` {``plant``, ``augmented``, ``loop``, ``kf``}
        and ``margins``.  Complex numbers are ``[re, im]`` pairs.
    """
    omega = DEFAULT_OMEGA if omega is None else omega
    A, B, C, G, H = design.A, design.B, design.C, design.G, design.H
    n = A.shape[0]
    m = 10 if n == 14 else n - 2  # the vehicle's states (with integral action: not xi)
    Ap, Bp, Cp = A[:m, :m], A[:m, n - 2 :], C[:, :m]

    def pairs(z):
        return [[float(np.real(v)), float(np.imag(v))] for v in z]

    margins = design.margins or mimo_margins(A, B, C, G, H, omega)
    return {
        "poles": pairs(_sorted_eig(A)),
        "zeros": pairs(transmission_zeros(A, B, C)),
        "ranks": ranks(A, B, C),
        "closed_loop_poles": pairs(closed_loop_poles(A, B, C, G, H)),
        "compensator_poles": pairs(_sorted_eig(A - B @ G - H @ C)),
        "crossover_rad_s": {
            "plant": crossovers(plant_ss(Ap, Bp, Cp), omega),
            "augmented": crossovers(plant_ss(A, B, C), omega),
            "kf": crossovers(kf_ss(A, C, H), omega),
            "loop": crossovers(loop_ss(A, B, C, G, H), omega),
        },
        "margins": margins,
    }
