"""The autopilot of N vehicles at once, for Monte Carlo campaigns: the names of the array-valued
core, which lives in :mod:`sub_autopilot.autopilot`.

:class:`~sub_autopilot.autopilot.FleetAutopilot` IS the autopilot (one step logic: references,
error limits, integrator holds, feedforward, the compensator, the monitor, the envelope
recovery, the safe state, every quantity an array over the vehicles);
:class:`~sub_autopilot.autopilot.Autopilot` is its case N = 1 with scalar measurements and a
:class:`~sub_autopilot.autopilot.Status`.  ``test/unit/test_fleet.py`` pins each row of a fleet
run to the scalar batch run of that vehicle (1e-9).
"""

from __future__ import annotations

from .autopilot import MODE_CODES, FleetAutopilot, FleetMeasurement, FleetStatus

__all__ = ["FleetMeasurement", "FleetStatus", "FleetAutopilot", "MODE_CODES"]
