"""The time series of one run, whatever produced it (a bag, the batch runner, a replay).

All arrays are SI (s, m, rad) so that a bag read back and a batch run in
memory are the same object; reports convert to degrees and feet at the edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Run", "OrderEvent"]


@dataclass
class OrderEvent:
    """One accepted order.

    Parameters
    ----------
    t : float
        Time the order takes effect, s.
    kind : str
        ``"heading"`` or ``"depth"``.
    value : float
        Ordered heading (rad, NED) or depth (m, positive down).
    ramp : bool
        True for a ramp order at ``rate``.
    rate : float
        rad/s or m/s; ignored for a step.
    """

    t: float
    kind: str
    value: float
    ramp: bool = False
    rate: float = 0.0


@dataclass
class Run:
    """Sampled signals of a run (one sample per control period unless noted).

    Attributes
    ----------
    t : (n,) array, s
        Sample times of the vehicle state.
    heading : (n,) array, rad
        True heading psi, unwrapped (continuous through +-pi).
    depth : (n,) array, m
        True depth z, positive down.
    speed : (n,) array, m/s
        Forward speed u.
    surfaces : (n, 3) array, rad
        Actual deflections [sternplane, fairwater, rudder] at ``t``.
    commands_t, commands : (k,) s and (k, 3) rad
        Commanded deflections (controller output) and their times.
    heading_reference, depth_reference : (k,) arrays, rad and m
        The compensator's references at ``commands_t`` (ramped), when known.
    orders : list of OrderEvent
        Orders in time order.
    meta : dict
        Scenario name, speed_kt, parameters, git revision, source file.
    reference_t : (j,) array, s, optional
        Times of ``heading_reference`` / ``depth_reference`` when they differ from
        ``commands_t`` (e.g. read from the controller status topic); empty means
        the references are sampled at ``commands_t``.
    measurements_t, measurements : (m,) s and (m, 3), optional
        What the controller was given: [heading rad (wrapped), depth m, speed m/s]
        at their stamps (sensor noise included); used by the bag replay.
    surfaces_actual_t, surfaces_actual : (a,) s and (a, 3) rad, optional
        Actual deflections at their own stamps, as the controller received them.
    pitch : (n,) array, rad, optional
        True pitch angle theta at ``t`` (positive bow up); empty when the source has
        none (metrics that need it are then None).
    """

    t: np.ndarray
    heading: np.ndarray
    depth: np.ndarray
    speed: np.ndarray
    surfaces: np.ndarray
    commands_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    commands: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    heading_reference: np.ndarray = field(default_factory=lambda: np.zeros(0))
    depth_reference: np.ndarray = field(default_factory=lambda: np.zeros(0))
    orders: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)
    reference_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    measurements_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    measurements: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    surfaces_actual_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    surfaces_actual: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    pitch: np.ndarray = field(default_factory=lambda: np.zeros(0))
