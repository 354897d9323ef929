"""A linear plant model in the thesis's state order, units and sign conventions.

``dx/dt = A (x - x0) + B (u - u0)``, ``y = C x`` with

* states ``u, v, w`` (ft/s), ``p, q, r`` (rad/s), ``phi, theta, psi`` (rad),
  ``z`` (ft, positive down);
* inputs ``sternplane, fairwater, rudder`` (rad; positive sternplane dives,
  positive rudder turns the vehicle to port);
* outputs ``psi`` (rad) and ``z`` (ft).

The same class holds the thesis's corrected models (:mod:`sub_sim.thesis_models`)
and the numerical linearizations of the project's nonlinear plant.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["STATES", "INPUTS", "OUTPUTS", "STATE_UNITS", "INPUT_UNITS", "LinearModel"]

STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "z")
INPUTS = ("sternplane", "fairwater", "rudder")
OUTPUTS = ("psi", "z")
STATE_UNITS = ("ft/s", "ft/s", "ft/s", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "ft")
INPUT_UNITS = ("rad", "rad", "rad")


def _output_matrix() -> np.ndarray:
    C = np.zeros((2, 10))
    C[0, STATES.index("psi")] = 1.0
    C[1, STATES.index("z")] = 1.0
    return C


@dataclass
class LinearModel:
    """Linear time-invariant model of the vehicle about a trim point.

    Parameters
    ----------
    speed_kt : float
        Nominal speed of the trim point, knots (the thesis's label: its
        "5 kt" model trims at 8.81 ft/s).
    A : (10, 10) array
        State matrix, thesis units (see module docstring).
    B : (10, 3) array
        Input matrix, columns sternplane, fairwater, rudder (per rad).
    x0 : (10,) array
        Trim state the model is linearized about.
    u0 : (3,) array
        Trim surface deflections, rad.
    source : str
        Provenance: thesis table and corrections, or the linearization that made it.
    """

    speed_kt: float
    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray
    u0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    source: str = ""
    C: np.ndarray = field(default_factory=_output_matrix)
    states: tuple = STATES
    inputs: tuple = INPUTS
    outputs: tuple = OUTPUTS

    def __post_init__(self):
        self.A = np.asarray(self.A, dtype=float)
        self.B = np.asarray(self.B, dtype=float)
        self.C = np.asarray(self.C, dtype=float)
        self.x0 = np.asarray(self.x0, dtype=float)
        self.u0 = np.asarray(self.u0, dtype=float)
        if self.A.shape != (10, 10) or self.B.shape != (10, 3) or self.C.shape != (2, 10):
            raise ValueError(
                f"LinearModel needs A 10x10, B 10x3, C 2x10; got {self.A.shape}, {self.B.shape}, {self.C.shape}"
            )

    @property
    def u0_fps(self) -> float:
        """Trim forward speed u0, ft/s."""
        return float(self.x0[0])

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State derivative of the linear model at state ``x`` and input ``u`` (full, not deviations)."""
        return self.A @ (np.asarray(x, float) - self.x0) + self.B @ (np.asarray(u, float) - self.u0)

    def poles(self) -> np.ndarray:
        """Eigenvalues of A, rad/s."""
        return np.linalg.eigvals(self.A)

    def to_dict(self) -> dict:
        """Plain-data form (lists) for JSON and YAML."""
        return {
            "speed_kt": float(self.speed_kt),
            "states": list(self.states),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "x0": self.x0.tolist(),
            "u0": self.u0.tolist(),
            "source": self.source,
            "units": {"states": list(STATE_UNITS), "inputs": list(INPUT_UNITS), "time": "s"},
        }
