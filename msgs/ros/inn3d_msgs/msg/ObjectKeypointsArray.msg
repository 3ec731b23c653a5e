std_msgs/Header header
ObjectKeypoints[] objects
