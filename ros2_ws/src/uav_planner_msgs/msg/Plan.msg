# A mission plan: the content of the plan JSON file (see the README's plan contract).

# header.frame_id: the frame of all positions, "map".
std_msgs/Header header
# Geodetic origin of the map frame (WGS84).
# [deg]
float64 origin_latitude_deg
# [deg]
float64 origin_longitude_deg
# [m]
float64 origin_altitude_m
# UAV flight altitude in the map frame [m], > 0
float64 altitude_m
# UAV speed [m/s], > 0
float64 speed_mps
# Maximum flight time from the battery (E_max / P_UAV) [s], > 0
float64 t_max_s
# Priority exponent I_w of the objective sum(w^I_w * t), >= 0
float64 iw
# Charging station (map frame, ENU) [m].
geometry_msgs/Point station
LinkBudget link
# Name of the method that produced the plan, e.g. "alg6".
string method
# Random seed of the method.
int64 seed
# Waypoints in flight order, the station first and last.
PlanWaypoint[] waypoints
PlannedUser[] users
# sum over served users of w^I_w * t_s [s]
float64 objective
# Time of arrival back at the station [s]
float64 mission_time_s
# True when every user that has a service area is served and mission_time_s <= t_max_s.
bool feasible
