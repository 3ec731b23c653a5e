# Parameters of inn3d_detector (ROS 2 parameter file: `inn3d_detector --ros-args --params-file THIS`).
# Every parameter the node has is listed with its default. (R): settable with `ros2 param set`.
/**:
  ros__parameters:
    # The detector's directory (detector.json, nanodet.onnx). Empty: the bundled models/detector
    # (NanoDet-m, COCO, from `scripts/import-detector`).
    detector_dir: ""
    # A managed node (lifecycle_msgs services, as inn3d_node): true configures (loads the detector)
    # and activates (subscribes and publishes) at start; false waits unconfigured.
    autostart: true
    # The lifecycle services' DDS layout: enhanced (rmw_fastrtps_cpp, rmw_connextdds) or cyclone
    # (rmw_cyclonedds_cpp), as inn3d_node's.
    service_mapping: enhanced
    # (R) COCO class names published (empty: all 80). inn3d_node lifts those of its class_ids:
    # a sofa model wants "couch", a table model "dining table", a swivel chair model "chair".
    classes: ["chair", "couch", "bed", "dining table", "car"]
    # (R) Detections scored below this are not published.
    score_threshold: 0.4
    # (R) A box overlapping a higher-scoring box of its class by more than this IoU is dropped.
    iou_threshold: 0.6
    # (R) Most detections per frame, best first.
    max_detections: 32
    # Inference backend: auto (ONNX Runtime from the PyPI onnxruntime wheel, else tract), ort, tract.
    backend: auto
    # Threads ONNX Runtime may use, and whether idle ones spin-wait (see inn3d.yaml).
    inference_threads: 2
    inference_spinning: false
    # Images waiting in the subscription (sensor-data QoS, best effort); a detector that falls
    # behind answers the newest frame and counts the others as dropped_overload.
    input_depth: 2
    # (R) Seconds between /diagnostics messages.
    diagnostics_period: 1.0
    # Where frames come from: dds (the image topic) or iceoryx2 (shared memory on this host, from
    # a camera publishing the layout of inn3d_node's frames; see inn3d.yaml).
    image_transport: dds
    # The iceoryx2 service of the frames; "" is inn3d/<image topic> (inn3d/image by default).
    iceoryx2_image_service: ""
    # QoS of any topic, as rclcpp's QoS overrides spell them (read at start-up; see inn3d.yaml):
    # qos_overrides:
    #   /image:
    #     subscription: {reliability: reliable}
