# Control surface deflections, rad.  Positive sternplane dives the vehicle,
# positive rudder turns it to port (the thesis's convention), positive
# fairwater (sail planes) dives it.
std_msgs/Header header   # stamp = time the deflections hold for
float64 sternplane       # rad
float64 fairwater        # rad
float64 rudder           # rad
# The safe state the sender asks for should its commands stop (the controller sends the
# trim deflections at the present scheduled speed with every command): where the actuator
# drives the surfaces when it loses the controller (actuator parameter safe_state = trim).
# NaN: not given (the actual deflections published by the actuator and the plant carry NaN).
# A publisher that leaves them unset sends 0.0, i.e. neutral surfaces.
float64 safe_sternplane  # rad
float64 safe_fairwater   # rad
float64 safe_rudder      # rad
