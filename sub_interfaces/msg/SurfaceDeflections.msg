# Control surface deflections, rad.  Positive sternplane dives the vehicle,
# positive rudder turns it to port (the thesis's convention), positive
# fairwater (sail planes) dives it.
std_msgs/Header header   # stamp = time the deflections hold for
float64 sternplane       # rad
float64 fairwater        # rad
float64 rudder           # rad
