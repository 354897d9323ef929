"""Ocean environment of the simulated vehicle: horizontal current and sensor noise.

Both are off by default.  Units: ft/s, ft, rad, s.

Current
    A horizontal, depth-uniform current, north and east components in ft/s.  With
    ``current_drift_period_s`` set, it varies slowly as a reversing (tidal-like) current,
    ``c(t) = c0 cos(2 pi t / period)``.  The plant's u, v, w are velocities relative to the water;
    for a neutrally buoyant vehicle in a spatially uniform current this is exact even when the
    current varies in time (the pressure-gradient force that accelerates the water accelerates
    the displaced-water mass of the hull equally), so the current only moves the earth-fixed
    position ``x`` (north), ``y`` (east).  Heading and depth are not affected.
Sensor noise
    Zero-mean Gaussian noise on the measured heading (rad) and depth (ft), from a seeded
    :class:`numpy.random.Generator`, so that a run is reproducible.
"""

from __future__ import annotations

import math

import numpy as np

from .units import wrap_angle

__all__ = ["Environment"]


def _finite(name, value, lo=-math.inf, hi=math.inf):
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{name} must be finite and in [{lo}, {hi}], got {value!r}")
    return v


class Environment:
    """Current and measurement noise.

    Parameters
    ----------
    current_north_fps, current_east_fps : float
        Current (set) components, ft/s, earth frame (NED).
    current_drift_period_s : float or None
        Period of the reversing current, s (> 0); ``None`` for a steady current.
    noise_psi_rad : float
        Standard deviation of heading measurement noise, rad (>= 0).
    noise_z_ft : float
        Standard deviation of depth measurement noise, ft (>= 0).
    seed : int
        Seed of the noise generator.
    """

    def __init__(
        self,
        current_north_fps=0.0,
        current_east_fps=0.0,
        current_drift_period_s=None,
        noise_psi_rad=0.0,
        noise_z_ft=0.0,
        seed=0,
    ):
        self.current_north_fps = _finite("current_north_fps", current_north_fps, -30.0, 30.0)
        self.current_east_fps = _finite("current_east_fps", current_east_fps, -30.0, 30.0)
        if current_drift_period_s is not None:
            current_drift_period_s = _finite("current_drift_period_s", current_drift_period_s, 1e-9)
        self.current_drift_period_s = current_drift_period_s
        self.noise_psi_rad = _finite("noise_psi_rad", noise_psi_rad, 0.0)
        self.noise_z_ft = _finite("noise_z_ft", noise_z_ft, 0.0)
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def __repr__(self):
        return (
            f"Environment(current_north_fps={self.current_north_fps}, "
            f"current_east_fps={self.current_east_fps}, "
            f"current_drift_period_s={self.current_drift_period_s}, "
            f"noise_psi_rad={self.noise_psi_rad}, noise_z_ft={self.noise_z_ft}, seed={self.seed})"
        )

    @property
    def has_current(self) -> bool:
        """True if the current is not identically zero."""
        return self.current_north_fps != 0.0 or self.current_east_fps != 0.0

    def current(self, t):
        """Current (north, east) at time ``t`` s, ft/s."""
        if self.current_drift_period_s is None:
            return self.current_north_fps, self.current_east_fps
        c = math.cos(2.0 * math.pi * t / self.current_drift_period_s)
        return self.current_north_fps * c, self.current_east_fps * c

    def reset(self, seed=None):
        """Restart the noise sequence (from ``seed``, default the constructor's)."""
        if seed is not None:
            self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def measure(self, psi_rad, z_ft, rng=None):
        """Measured heading (rad, wrapped to (-pi, pi]) and depth (ft), with noise if configured.

        ``rng`` overrides the environment's own seeded generator.
        """
        psi = float(psi_rad)
        z = float(z_ft)
        if not (math.isfinite(psi) and math.isfinite(z)):
            raise ValueError(f"cannot measure a non-finite state: psi={psi_rad!r} rad, z={z_ft!r} ft")
        g = self.rng if rng is None else rng
        if self.noise_psi_rad > 0.0:
            psi += self.noise_psi_rad * g.standard_normal()
        if self.noise_z_ft > 0.0:
            z += self.noise_z_ft * g.standard_normal()
        return wrap_angle(psi), z
