# Ordered heading.  A step (ramp = false) or a ramp at a given rate from the
# current reference.  Heading changes go the short way round.
std_msgs/Header header   # stamp = time the order takes effect; frame_id = map_ned (or empty)
float64 heading          # rad, NED, any value (wrapped by the receiver)
bool ramp                # false: step order; true: ramp at `rate`
float64 rate             # rad/s, > 0 when ramp is true
