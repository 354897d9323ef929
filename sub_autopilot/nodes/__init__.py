"""The SIL graph's ROS 2 nodes, one module each, and the shell they share.

* :mod:`.plant` (``plant_node``), :mod:`.controller` (``controller_node``),
  :mod:`.actuator` (``actuator_node``), :mod:`.recorder` (``recorder_node``):
  thin adapters around the plain-Python cores.
* :mod:`.shell` (spin loop, ``main()``, diagnostics) and :mod:`.lockstep` (the
  lockstep hand-shake publisher).
* :mod:`.end_guard`: a node told to stop is gone within ``END_TIMEOUT_S`` (no ROS import).

The topics, types and QoS are in :mod:`sub_autopilot.graph`.  Importing this package
does not import rclpy; importing a node module does.
"""
