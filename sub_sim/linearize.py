"""Numerical linearization of a plant about its straight-flight trim.

Central-difference Jacobians of ``xdot = f(x, delta)`` with respect to the ten thesis states
(u v w p q r phi theta psi z) and the three surfaces give ``A`` (10x10, = M^-1 A of the thesis),
``B`` (10x3) and ``C`` (psi, z), in thesis units and order (Table 2.1).  Extra internal states
(shaft speed, vortex memory) are held at their trim values.
"""

from __future__ import annotations

import numpy as np

from .linear_model import LinearModel
from .units import kt_to_fps

__all__ = ["linearize", "jacobians", "poles_zeros", "transmission_zeros", "thesis_trim_speed_kt"]

_STEP_X = np.array([1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-3])
_STEP_U = 1e-6


def jacobians(plant, x0, delta0, t=0.0):
    """Central-difference Jacobians (A 10x10, B 10x3) of ``plant.derivatives`` at (x0, delta0)."""
    x0 = np.asarray(x0, dtype=float)
    d0 = np.asarray(delta0, dtype=float)
    A = np.empty((10, 10))
    B = np.empty((10, 3))
    for j in range(10):
        e = np.zeros_like(x0)
        e[j] = _STEP_X[j]
        A[:, j] = (plant.derivatives(t, x0 + e, d0)[:10] - plant.derivatives(t, x0 - e, d0)[:10]) / (2 * _STEP_X[j])
    for j in range(3):
        e = np.zeros(3)
        e[j] = _STEP_U
        B[:, j] = (plant.derivatives(t, x0, d0 + e)[:10] - plant.derivatives(t, x0, d0 - e)[:10]) / (2 * _STEP_U)
    return A, B


def thesis_trim_speed_kt(label_kt):
    """Speed (kt) of the thesis's trim for its model labelled 5, 10 or 20 kt (8.81, 16.7, 33.33 ft/s).

    Linearize the nonlinear plant here to compare with the thesis tables.
    """
    from .thesis_models import THESIS_U0_FPS
    from .units import fps_to_kt

    if float(label_kt) not in THESIS_U0_FPS:
        raise ValueError(f"the thesis has models labelled 5, 10, 20 kt only, not {label_kt!r}")
    return float(fps_to_kt(THESIS_U0_FPS[float(label_kt)]))


def linearize(plant, speed_kt):
    """Linear model of ``plant`` about its trim at ``speed_kt`` (5..30 kt).

    Returns
    -------
    LinearModel
        ``A`` 10x10, ``B`` 10x3 (sternplane, fairwater, rudder), ``C`` 2x10 (psi, z), about
        ``x0`` (first ten trim states) and ``u0`` (trim deflections).
    """
    tr = plant.trim(speed_kt)
    A, B = jacobians(plant, tr.x, tr.delta)
    return LinearModel(
        speed_kt=float(speed_kt),
        A=A,
        B=B,
        x0=tr.x[:10].copy(),
        u0=tr.delta.copy(),
        source=f"numerical linearization of {plant!r} at {speed_kt} kt "
        f"(u0 = {tr.x[0]:.4f} ft/s; {kt_to_fps(speed_kt):.4f} ft/s asked)",
    )


def transmission_zeros(A, B, C):
    """Finite transmission zeros of the square system (A, B, C, D=0), rad/s."""
    from scipy.linalg import eigvals

    n = A.shape[0]
    m = B.shape[1]
    if C.shape[0] != m:
        raise ValueError(f"transmission zeros need a square system, got {C.shape[0]} outputs, {m} inputs")
    P = np.block([[A, B], [C, np.zeros((m, m))]])
    Q = np.zeros_like(P)
    Q[:n, :n] = np.eye(n)
    z = eigvals(P, Q)
    z = z[np.isfinite(z)]
    return z[np.abs(z) < 1e6]


def poles_zeros(model, inputs=(0, 2)):
    """Poles (eigenvalues of A) and transmission zeros of ``model`` from the given input columns.

    The thesis's design plant uses sternplane and rudder (columns 0 and 2), outputs psi and z.
    """
    A = np.asarray(model.A)
    B = np.asarray(model.B)[:, list(inputs)]
    C = np.asarray(model.C)
    return np.linalg.eigvals(A), transmission_zeros(A, B, C)
