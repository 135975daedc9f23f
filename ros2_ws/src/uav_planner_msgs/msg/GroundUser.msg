# A ground user waiting for service.

# Unique, non-empty id.
string id
# Position in the map frame (ENU) [m]; z is the height above the origin's ground (0 = ground).
geometry_msgs/Point position
# Priority w, in (0, 1]; higher is more urgent (served earlier, with a stricter BER).
float64 priority
