# The 2D keypoints of one detected object, in pixels of the input image (origin top-left).
std_msgs/Header header            # stamp and frame_id copied from the input image
string detection_id               # vision_msgs/Detection2D.id of the detection, or empty
string category                   # chair, swivelchair, bed, sofa, table, car
string[] names                    # keypoint names, in the model's order
vision_msgs/Point2D[] points      # one per name
float32[] scores                  # heatmap peak per keypoint, in [0, 1]
bool[] visible                    # false where the keypoint is judged occluded or out of frame
vision_msgs/BoundingBox2D bbox    # the crop the keypoints were estimated in
float32 confidence                # object-level confidence in [0, 1]
