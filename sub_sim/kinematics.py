"""Exact Euler-angle kinematics (Milliken 1984, Appendix A, "kinematic relations").

Body axes x forward, y starboard, z down; Euler angles roll phi, pitch theta, heading psi
(rad, z-y-x sequence, heading clockwise from north).  Velocities in ft/s, rates in rad/s.
No small-angle approximation; the attitude is singular at theta = +-90 deg, which the
function reports instead of returning infinities.
"""

from __future__ import annotations

import math

__all__ = ["euler_rates", "position_rates"]


def euler_rates(p, q, r, phi, theta):
    """Euler-angle rates (phi_dot, theta_dot, psi_dot), rad/s, from body rates p, q, r (rad/s).

    Equivalent to the thesis's implicit form
    ``phi_dot = p + psi_dot sin(theta)``, ``theta_dot = (q - psi_dot cos(theta) sin(phi))/cos(phi)``,
    ``psi_dot = (r + theta_dot sin(phi))/(cos(theta) cos(phi))``.
    """
    ct = math.cos(theta)
    if abs(ct) < 1e-9:
        raise ValueError(f"Euler kinematics singular at theta={math.degrees(theta):.6g} deg (allowed |theta| < 90 deg)")
    sp = math.sin(phi)
    cp = math.cos(phi)
    a = q * sp + r * cp
    return p + a * math.sin(theta) / ct, q * cp - r * sp, a / ct


def position_rates(u, v, w, phi, theta, psi):
    """Earth-frame velocity (north, east, down), ft/s, of body-frame velocity (u, v, w) ft/s."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    ss, cs = math.sin(psi), math.cos(psi)
    north = u * cs * ct + v * (cs * st * sf - ss * cf) + w * (cs * st * cf + ss * sf)
    east = u * ss * ct + v * (ss * st * sf + cs * cf) + w * (ss * st * cf - cs * sf)
    down = -u * st + v * ct * sf + w * ct * cf
    return north, east, down
