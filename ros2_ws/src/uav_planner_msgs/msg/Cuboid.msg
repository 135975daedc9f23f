# One oriented cuboid obstacle in the map frame (ENU, metres, REP 103), as vision_msgs'
# BoundingBox3D: a box of the given size centred at pose, rotated about +z only.

# pose.position: centre of the box [m]; pose.orientation: a rotation about +z (yaw) only.
geometry_msgs/Pose pose
# size.x: length along the box's own x axis [m], > 0; size.y: width along its y axis [m], > 0;
# size.z: height from base to top [m], > 0. Base z = pose.position.z - size.z / 2.
geometry_msgs/Vector3 size
# Id of the map feature (building) this cuboid covers, e.g. "way/12345"; may repeat.
string building_id
