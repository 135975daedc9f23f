"""Line-of-sight geometry against cuboid obstacles."""
