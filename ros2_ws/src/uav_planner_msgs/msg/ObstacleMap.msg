# The obstacles of a map as cuboids in a local ENU frame, with that frame's geodetic origin.

# header.frame_id: the local frame of the cuboids, "map".
std_msgs/Header header
# Geodetic origin of the map frame (WGS84): the point x = y = z = 0.
# [deg], -90..90
float64 origin_latitude_deg
# [deg], -180..180
float64 origin_longitude_deg
# [m], ellipsoidal height of the origin
float64 origin_altitude_m
# Path or name of the map file the obstacles were read from.
string source
Cuboid[] cuboids
