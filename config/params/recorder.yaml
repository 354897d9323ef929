# recorder_node (sub_autopilot/nodes/recorder.py): every topic of a run into one MCAP bag.
recorder:
  ros__parameters:
    # Output: bag_path if set, else the bag directory <bag_dir>/<run_name> (metadata.yaml +
    # <run_name>_0.mcap, as ros2 bag record writes it; run_name empty: run_<UTC time>).
    bag_path: ""
    bag_dir: bags
    run_name: ""
    # Every topic of docs/ARCHITECTURE.md (/tf is skipped where tf2_msgs is not installed).
    topics:
      - /sub/measurement
      - /sub/state
      - /sub/odom
      - /tf
      - /sub/orders/heading
      - /sub/orders/depth
      - /sub/orders/accepted
      - /sub/surfaces/command
      - /sub/surfaces/actual
      - /sub/controller/status
      - /diagnostics
      - /clock
      - /sub/run_info
      - /parameter_events
    # Reliable keep_last history of each subscription (orders: transient_local, depth 10).
    depth: 10000
    # At most this much wall time of data is unwritten (what a SIGKILL loses), s.
    flush_interval_s: 0.5
    # Refuse to start with less free space on the bag's file system, MB.
    min_free_mb: 64.0
    # Every this much wall time, free native heap pages go back to the system (glibc
    # malloc_trim): a 10 h lockstep recording levels off at 86.6 MB instead of 87.8 MB
    # (bench/README.md, the recorder's memory); 0: never, s.
    heap_trim_interval_s: 10.0
    # Stop writing (WARN on /diagnostics; the bag is still closed properly) once the bag holds
    # this many MB; 0: no cap.  The launch file passes 100 (a bounded default for interactive use).
    max_bag_size_mb: 0.0
    # Live view in Foxglove (docs/foxglove.md; sub-sil run --foxglove PORT): every recorded
    # topic over the Foxglove WebSocket protocol on this port (0: any free port; -1: off).
    foxglove_port: -1
    foxglove_host: 127.0.0.1
