std_msgs/Header header
inn3d_msgs/ObjectKeypoints[] objects
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: inn3d_msgs/ObjectKeypoints
std_msgs/Header header
string detection_id
string category
string[] names
vision_msgs/Point2D[] points
float32[] scores
bool[] visible
vision_msgs/BoundingBox2D bbox
float32 confidence
================================================================================
MSG: vision_msgs/Point2D
float64 x
float64 y
================================================================================
MSG: vision_msgs/BoundingBox2D
vision_msgs/Pose2D center
float64 size_x
float64 size_y
================================================================================
MSG: vision_msgs/Pose2D
vision_msgs/Point2D position
float64 theta
