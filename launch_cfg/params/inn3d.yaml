# Parameters of inn3d_node (ROS 2 parameter file: `inn3d_node --ros-args --params-file THIS`).
# Every parameter the node has is listed with its default.
/**:
  ros__parameters:
    # Exported model directory (model.json, keypoints.onnx, interpreter.onnx). Empty: the bundled
    # chair model (models/chair_photo: the estimator on the pretrained backbone, for real cameras).
    model_dir: ""
    # Several categories in one node, instead of model_dir: model directories, or the names of
    # bundled ones (e.g. [chair_photo, sofa, table, bed]). Each detection goes to the first model
    # whose category or COCO classes name its class (chair and swivelchair: chair; sofa: couch;
    # table: dining table; bed; car), the crops of each model are batched, and every output
    # carries its object's category. [""]: one model (model_dir).
    models: [""]
    # With models: each one's size prior (the skeleton's diagonal in metres), in the same order.
    # [""]: each category's typical size (chair 1.1, sofa 2.35, table 1.9, bed 2.8, car 5.07).
    object_sizes: [""]
    # A managed node (lifecycle_msgs services ~/change_state, ~/get_state, ...): true configures
    # (loads the model) and activates (subscribes and publishes) at start; false starts
    # unconfigured, for a lifecycle manager or `ros2 lifecycle set` to drive.
    autostart: true
    # How the lifecycle services are laid out on DDS, as the RMW of whoever calls them has it:
    # enhanced (rmw_fastrtps_cpp, rmw_connextdds: ROS 2's default) or cyclone (rmw_cyclonedds_cpp).
    service_mapping: enhanced
    # Inference backend: auto (ONNX Runtime from the PyPI onnxruntime wheel, else tract), ort, tract.
    backend: auto
    # Threads ONNX Runtime may use.
    inference_threads: 2
    # ONNX Runtime's idle threads spin-wait: false (never; suits a robot whose other nodes share
    # the CPU), during_run (between a graph's ops, asleep between frames), true (always: a core
    # kept busy). docs/benchmarks.md, "The graphs at a camera's rate", measures all three.
    inference_spinning: false
    # When the keypoint estimator runs its int8 graph (keypoints_int8.onnx,
    # scripts/quantize-estimator). auto: only where it is safe on this CPU (VNNI, or weights
    # quantized so that x86 without VNNI cannot saturate them), where the model card measured it
    # no less accurate than float on this kind of CPU, and where a timing at load shows it
    # faster; the choice, its reason and the CPU are logged once and in /diagnostics.
    # true: whenever the model has one; false: the float graph. tract always runs the float graph.
    int8_estimator: auto
    # Pair images with vision_msgs/Detection2DArray on `detections` by header.stamp. false: every
    # image is one centred object (the paper's setting).
    use_detections: true
    # Subscribe to `depth` (sensor_msgs/Image registered to the colour camera: 16UC1 in mm or
    # 32FC1 in m), paired with each frame by header.stamp within sync_slop: each metric pose is
    # scaled to the robust depth at its visible keypoints. Without depth, the object_size prior.
    use_depth: false
    # Detection class ids this node lifts; empty: every detection.
    class_ids: [""]
    # Detections scored below this are skipped.
    min_detection_score: 0.0
    # The detection box is scaled by this about its centre, then grown to the model's aspect ratio.
    crop_margin: 1.0
    # Most detections lifted per frame; the rest are counted in diagnostics (too_many_objects).
    max_objects: 16
    # Approximate sync: largest stamp difference (s) of a pair, and how many messages wait per topic.
    sync_slop: 0.05
    sync_queue_size: 10
    # A stamp more than this many seconds from the other topic's newest (a far-future stamp, a
    # clock jump) may still pair but cannot expire other messages; unpaired, it is counted as
    # image_stamp_skewed / detections_stamp_skewed. The first pair after a clock jump recovers.
    max_stamp_skew: 5.0
    # QoS of the inputs (sensor data): best_effort or reliable, keep-last depth. Outputs are reliable.
    input_reliability: best_effort
    input_depth: 5
    # Keypoints whose heatmap peak is below this are published with visible = false.
    keypoint_score_threshold: 0.2
    # Run the keypoint estimator on each crop and on its mirror image and average the heatmaps,
    # left and right swapped back: more accurate keypoints for twice the estimator's time.
    mirror_averaging: false
    # Refine each object after the interpreter: a few Levenberg-Marquardt steps fitting the
    # skeleton's projection to the decoded keypoints (weighted by their scores), pulled towards
    # the interpreter's answer and kept in the category's ranges. Off: with today's estimators
    # it fits their keypoint errors (chair renders: reprojected PCK@0.1 75.9 -> 46.5 %); it
    # helps where the keypoints are good (real labels: `inn3d lift`, on by default there).
    refine: false
    # Size prior that fixes the metric scale: the object's skeleton diagonal in metres, and its
    # relative standard deviation (the depth variance in the pose covariance).
    object_size: 1.1
    object_size_rel_std: 0.25
    # Seconds a marker stays when no newer one replaces it.
    marker_lifetime: 0.5
    # Track ids keep an object's marker ids (ns inn3d/<category>, ids 2k and 2k+1) and /tf frame
    # while it stays in view: a box continues the track whose last box overlaps it most, with at
    # least this IoU; a track unseen for track_timeout seconds (header time) ends.
    track_min_iou: 0.3
    track_timeout: 1.0
    # Filter each track's pose over time: rotation on SO(3) and translation with constant-velocity
    # Kalman filters (response time smoothing_time_constant seconds; a steady motion is followed
    # without lag), shape and 1/f smoothed over smoothing_shape_time_constant seconds. The
    # published pose, 3D keypoints and covariance are the filter's; 2D keypoints stay the frame's.
    # A view more than flip_gate_deg from the track's (the interpreter's side-to-back flips) or a
    # translation more than outlier_gate_sigma standard deviations off is held back until it has
    # lasted flip_hold_frames frames. Counted in /diagnostics (filter_view_flip_held, filter_view_switched,
    # filter_translation_outlier_held, filter_translation_jumped). All settable at runtime.
    smoothing: true
    smoothing_time_constant: 0.4
    smoothing_shape_time_constant: 1.0
    flip_gate_deg: 30.0
    flip_hold_frames: 5
    outlier_gate_sigma: 4.0
    # Publish one /tf frame per object, named <tf_child_prefix>_<track id>, child of the image's frame.
    publish_tf: false
    tf_child_prefix: inn3d_object
    # Period of /diagnostics (s).
    diagnostics_period: 1.0
    # Render debug_image (overlay) while it has subscribers.
    debug_image: true
    # Take the node's clock (the stamps of /diagnostics) from /clock (rosgraph_msgs/Clock), as
    # `inn3d_bag play --clock` or `ros2 bag play --clock` publish it. Outputs always carry their
    # input's stamp.
    use_sim_time: false
    # Where frames come from: dds (the image topic) or iceoryx2 (shared memory on this host,
    # read in place; detections and camera_info still come over DDS, paired by stamp).
    image_transport: dds
    # The iceoryx2 service of the frames; "" is inn3d/<image topic> (inn3d/image by default).
    iceoryx2_image_service: ""
    # Republish each processed frame with its results (object records, then the pixels) on this
    # iceoryx2 service for consumers on this host; "" publishes none. Layout: README, "Zero-copy".
    iceoryx2_results_service: ""
    # QoS of any topic, as rclcpp's QoS overrides spell them (read at start-up):
    # qos_overrides.<absolute topic after remapping>.<publisher|subscription>.<policy>, with
    # reliability (reliable, best_effort), history (keep_last, keep_all), depth, durability
    # (volatile, transient_local). Without them: inputs as input_reliability/input_depth say,
    # outputs reliable, volatile, keep last 10 (debug_image 2). For example:
    # qos_overrides:
    #   /image:
    #     subscription: {reliability: reliable, depth: 2}
    #   /skeletons:
    #     publisher: {durability: transient_local, depth: 1}
