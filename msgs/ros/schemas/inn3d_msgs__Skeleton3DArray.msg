std_msgs/Header header
inn3d_msgs/Skeleton3D[] skeletons
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: inn3d_msgs/Skeleton3D
std_msgs/Header header
string detection_id
string category
string[] names
geometry_msgs/Point[] points
uint32[] edges
float64[] alpha
geometry_msgs/PoseWithCovariance pose
float64 inv_focal
float32 confidence
bool metric
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/PoseWithCovariance
geometry_msgs/Pose pose
float64[36] covariance
================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
