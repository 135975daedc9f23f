# One waypoint of a plan, in flight order.

# Position in the map frame (ENU) [m].
geometry_msgs/Point position
# Time the UAV reaches this waypoint after leaving the station [s], >= 0.
float64 t_s
# Ids of the users whose service starts at this waypoint (may be empty).
string[] serves
