"""Unit conversions and the one angle-wrapping helper.

The cores keep the thesis's units (ft, ft/s, rad, s) so that their matrices
compare entry by entry with the thesis; ROS topics carry SI (m, m/s, rad).
Convert at one boundary only, with these functions.
"""

import math

import numpy as np

__all__ = [
    "FT",
    "KNOT",
    "KNOT_FPS",
    "ft_to_m",
    "m_to_ft",
    "kt_to_fps",
    "fps_to_kt",
    "kt_to_mps",
    "mps_to_kt",
    "wrap_angle",
    "deg",
    "rad",
]

FT = 0.3048  #: metres per foot
KNOT = 1852.0 / 3600.0  #: metres per second per knot
KNOT_FPS = KNOT / FT  #: feet per second per knot


def ft_to_m(x):
    """Feet to metres."""
    return x * FT


def m_to_ft(x):
    """Metres to feet."""
    return x / FT


def kt_to_fps(x):
    """Knots to ft/s."""
    return x * KNOT_FPS


def fps_to_kt(x):
    """ft/s to knots."""
    return x / KNOT_FPS


def kt_to_mps(x):
    """Knots to m/s."""
    return x * KNOT


def mps_to_kt(x):
    """m/s to knots."""
    return x / KNOT


def deg(x):
    """Radians to degrees."""
    return np.degrees(x)


def rad(x):
    """Degrees to radians."""
    return np.radians(x)


def wrap_angle(a):
    """Wrap an angle (rad, scalar or array) to (-pi, pi].

    Every difference of headings in the project goes through this function,
    so that 350 deg -> 10 deg is +20 deg, not -340 deg.
    """
    if np.ndim(a) == 0:
        w = math.remainder(float(a), 2.0 * math.pi)  # in [-pi, pi]
        return math.pi if w == -math.pi else w
    w = np.remainder(np.asarray(a, float) + np.pi, 2.0 * np.pi) - np.pi  # [-pi, pi)
    return np.where(w == -np.pi, np.pi, w)
