#!/usr/bin/env python3
"""Writes msgs/ros/schemas/<pkg>__<Name>.msg: the full ROS 2 message definition of every topic
type inn3d records (the type's .msg text, then each dependency after a `====…` line and
`MSG: pkg/Name`, the "ros2msg" schema encoding of MCAP that rosbag2 and Foxglove read), from the
rosbags Jazzy typestore and our .msg files. `cargo test -p inn3d-msgs` checks the files are
current; rerun this after changing a .msg file.

    gen_schemas.py [--check]
"""
import pathlib
import sys

from ros_types import MSGS, typestore

TOPIC_TYPES = [
    "sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/CameraInfo",
    "vision_msgs/msg/Detection2DArray", "vision_msgs/msg/Detection3DArray",
    "visualization_msgs/msg/MarkerArray", "diagnostic_msgs/msg/DiagnosticArray", "tf2_msgs/msg/TFMessage",
    "inn3d_msgs/msg/ObjectKeypointsArray", "inn3d_msgs/msg/Skeleton3DArray", "rosgraph_msgs/msg/Clock",
]

store = typestore("jazzy")
out = MSGS / "ros/schemas"
stale = []
for typename in TOPIC_TYPES:
    text, _ = store.generate_msgdef(typename, ros_version=2)
    path = out / (typename.replace("/msg/", "__").replace("/", "__") + ".msg")
    if "--check" in sys.argv:
        if not path.exists() or path.read_text() != text:
            stale.append(path.name)
    else:
        path.write_text(text)
if stale:
    sys.exit(f"stale schemas (run msgs/tests/gen_schemas.py): {stale}")
