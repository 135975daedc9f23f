# The full set of registered ground users.

# header.frame_id: the frame of the positions, "map".
std_msgs/Header header
GroundUser[] users
