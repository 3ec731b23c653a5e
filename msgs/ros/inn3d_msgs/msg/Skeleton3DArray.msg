std_msgs/Header header
Skeleton3D[] skeletons
