# Full state of the simulated vehicle, for analysis and tools (SI units).
# Body axes base_link_fsd: x forward, y starboard, z down.  World frame map_ned.
std_msgs/Header header   # stamp = simulation time; frame_id = map_ned
float64 u                # surge velocity, m/s
float64 v                # sway velocity, m/s
float64 w                # heave velocity, m/s
float64 p                # roll rate, rad/s
float64 q                # pitch rate, rad/s
float64 r                # yaw rate, rad/s
float64 roll             # phi, rad
float64 pitch            # theta, rad
float64 heading          # psi, rad, wrapped to (-pi, pi]
float64 depth            # z, m, positive down
float64 north            # x position in map_ned, m
float64 east             # y position in map_ned, m
float64 heading_unwrapped  # psi accumulated without wrapping, rad
SurfaceDeflections surfaces  # deflections applied over the step ending at this stamp
