# The obstacles of a map in a local ENU frame, with that frame's geodetic origin: a
# conservative cover of cuboids and, when the map has buildings, the exact model as prisms.

# header.frame_id: the local frame of the cuboids and prisms, "map".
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
# The conservative cover: cuboids whose union contains every building; used for flying (the
# clearance check, the transit graph, keep-out zones) and for display.
Cuboid[] cuboids
# The exact model: each building's footprint split into convex pieces that tile it; used for
# line of sight and the service regions (a building whose footprint could not be split comes
# as its cuboids' rectangles). Empty when the map is made of cuboids only (a cuboid file, a
# synthetic map): consumers then take the cuboids as the prisms.
Prism[] prisms
