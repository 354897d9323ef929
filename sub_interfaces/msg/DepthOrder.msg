# Ordered depth.  A step (ramp = false) or a ramp at a given rate.
std_msgs/Header header   # stamp = time the order takes effect; frame_id = map_ned (or empty)
float64 depth            # m, positive down
bool ramp                # false: step order; true: ramp at `rate`
float64 rate             # m/s, > 0 when ramp is true
