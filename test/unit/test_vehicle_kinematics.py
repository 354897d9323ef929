"""Exact Euler kinematics against a rotation-matrix construction."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sub_sim.kinematics import euler_rates, position_rates


def _R(phi, theta, psi):
    cf, sf, ct, stt, cs, ss = (
        math.cos(phi),
        math.sin(phi),
        math.cos(theta),
        math.sin(theta),
        math.cos(psi),
        math.sin(psi),
    )
    Rz = np.array([[cs, -ss, 0], [ss, cs, 0], [0, 0, 1]])
    Ry = np.array([[ct, 0, stt], [0, 1, 0], [-stt, 0, ct]])
    Rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    return Rz @ Ry @ Rx


ang = st.floats(-1.2, 1.2)


@settings(max_examples=50, deadline=None)
@given(ang, ang, st.floats(-3.1, 3.1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_euler_rates_reproduce_body_rates_of_the_rotation(phi, theta, psi, p, q, r):
    """R^T dR/dt must equal the skew matrix of (p, q, r)."""
    fd, td, sd = euler_rates(p, q, r, phi, theta)
    h = 1e-6
    R0 = _R(phi, theta, psi)
    R1 = _R(phi + h * fd, theta + h * td, psi + h * sd)
    Rm = _R(phi - h * fd, theta - h * td, psi - h * sd)
    W = R0.T @ (R1 - Rm) / (2 * h)
    got = np.array([W[2, 1], W[0, 2], W[1, 0]])
    assert np.allclose(got, [p, q, r], atol=1e-6), f"{got} vs {(p, q, r)}"


@settings(max_examples=50, deadline=None)
@given(ang, ang, st.floats(-3.1, 3.1), st.floats(-40, 40), st.floats(-5, 5), st.floats(-5, 5))
def test_position_rates_are_the_rotation_of_body_velocity(phi, theta, psi, u, v, w):
    got = np.array(position_rates(u, v, w, phi, theta, psi))
    assert np.allclose(got, _R(phi, theta, psi) @ [u, v, w], atol=1e-9)


def test_thesis_linear_kinematic_entries():
    """Table C.2 row z: dz/dtheta = -u0, dz/dv = sin(phi0); row theta: d theta_dot/dr = -sin(phi0)."""
    phi0 = 1.0626e-4
    assert abs(position_rates(33.33, 0, 0, phi0, 1e-6, 0)[2] / 1e-6 + 33.33) < 1e-4
    assert abs(position_rates(0, 1.0, 0, phi0, 0, 0)[2] - math.sin(phi0)) < 1e-12
    assert abs(euler_rates(0, 0, 1.0, phi0, 0)[1] + math.sin(phi0)) < 1e-12


def test_euler_singularity_is_reported_not_infinite():
    with pytest.raises(ValueError, match="theta"):
        euler_rates(0, 0, 0.1, 0, math.pi / 2)
