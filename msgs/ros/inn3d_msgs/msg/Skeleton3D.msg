# One object's 3D skeleton (3D-INN: Y = sum_k alpha_k B_k) and pose in the camera optical frame.
std_msgs/Header header                  # stamp and frame_id copied from the input image
string detection_id
string category
string[] names                          # keypoint names, in the model's order
geometry_msgs/Point[] points            # 3D keypoints in header.frame_id (metres when metric)
uint32[] edges                          # wireframe: pairs of indices into points, flattened
float64[] alpha                         # structural parameters (alpha_0 = scale, then bases)
geometry_msgs/PoseWithCovariance pose   # object frame (y up, z front) in the camera frame
float64 inv_focal                       # predicted 1/f in crop pixels (0 = parallel projection)
float32 confidence
bool metric                             # false: pose in crop units (no CameraInfo), scale unknown
