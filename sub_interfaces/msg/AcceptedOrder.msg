# One order the controller accepted, from any source (a topic order, an action goal, or the
# controller itself: the hold after a lowered depth envelope, the rest point of a canceled
# goal).  Published by the controller on /sub/orders/accepted (reliable, transient_local,
# keep_last 100: sub_autopilot/graph.py), recorded in the bag; the analysis judges these
# orders only, and a restarted controller resumes the orders in force from them.  SI.
std_msgs/Header header        # stamp = time the order takes effect (as scheduled); frame_id map_ned
builtin_interfaces/Time accepted  # wall time the controller accepted it (orders equal stamps)
string source                 # /sub/orders/heading, /sub/orders/depth, /sub/order (action), controller
string source_id              # topic: "<order stamp ns>@<DDS source timestamp ns>"; action: goal id
                              # (32 hex digits); controller: what it did ("envelope hold", "cancel")
bool set_heading              # this order sets the heading
float64 heading               # rad, NED, as ordered (in [-2 pi, 2 pi])
bool heading_ramp             # false: step; true: ramp at heading_rate
float64 heading_rate          # rad/s
bool set_depth                # this order sets the depth
float64 depth                 # m, positive down
bool depth_ramp               # false: step; true: ramp at depth_rate
float64 depth_rate            # m/s
