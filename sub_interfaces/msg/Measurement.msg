# Heading, depth and speed of the vehicle as the autopilot's sensors give them.
# SI units, REP-103 / draft REP-156 marine conventions: heading in the NED frame
# (map_ned), clockwise from north seen from above; depth positive down.
std_msgs/Header header   # stamp = sample time; frame_id = map_ned
float64 heading          # psi, rad, wrapped to (-pi, pi]
float64 depth            # z, m, positive down
float64 speed            # forward speed through the water u, m/s (the gain schedule's variable)
