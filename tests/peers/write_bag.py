#!/usr/bin/env python3
"""Writes rosbag2 bags for the tests with an independent writer, the PyPI `rosbags` package.

Reads FRAMES_DIR/frames.json (serde JSON of our messages, written by the Rust test: each frame's
image without pixels and the raw/PNG pixel files, detections, camera_info, ground truth) and
writes OUT as a rosbag2 bag directory with the chosen storage plugin and typestore.

    write_bag.py FRAMES_DIR OUT --storage mcap|sqlite3 --distro jazzy|humble [--compressed] [--bad]

--compressed stores the images as sensor_msgs/CompressedImage (PNG) on /image. --bad adds what a
real bag can hold that evaluation must survive: a topic nobody reads (/chatter), a topic of the
wrong type (/camera_info as std_msgs/String), garbage bytes on /detections, and one frame written
after the next (its stamps go back in time).
"""
import argparse
import json
import pathlib
import sys

from rosbags.rosbag2 import StoragePlugin, Writer

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "msgs/tests"))
from ros_types import build, typestore  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("frames", type=pathlib.Path)
ap.add_argument("out", type=pathlib.Path)
ap.add_argument("--storage", choices=["mcap", "sqlite3"], required=True)
ap.add_argument("--distro", choices=["jazzy", "humble"], default="jazzy")
ap.add_argument("--compressed", action="store_true")
ap.add_argument("--bad", action="store_true")
args = ap.parse_args()

store = typestore(args.distro)
frames = json.loads((args.frames / "frames.json").read_text())
plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[args.storage]
image_type = "sensor_msgs/msg/CompressedImage" if args.compressed else "sensor_msgs/msg/Image"
if args.bad:
    frames[3], frames[4] = frames[4], frames[3]


def cdr(typename, value):
    return bytes(store.serialize_cdr(build(store, typename, value), typename))


with Writer(args.out, version=9, storage_plugin=plugin) as writer:
    def connection(topic, typename):
        return writer.add_connection(topic, typename, typestore=store)

    image_c = connection("/image", image_type)
    det_c = connection("/detections", "vision_msgs/msg/Detection2DArray")
    info_c = connection("/camera_info", "std_msgs/msg/String" if args.bad else "sensor_msgs/msg/CameraInfo")
    gt_kp_c = connection("/ground_truth/keypoints", "inn3d_msgs/msg/ObjectKeypointsArray")
    gt_sk_c = connection("/ground_truth/skeletons", "inn3d_msgs/msg/Skeleton3DArray")
    chatter_c = connection("/chatter", "std_msgs/msg/String") if args.bad else None
    t = 1_000_000_000
    for i, frame in enumerate(frames):
        def write(conn, data):
            global t
            t += 1_000_000
            writer.write(conn, t, data)

        write(gt_kp_c, cdr("inn3d_msgs/msg/ObjectKeypointsArray", frame["truth_keypoints"]))
        write(gt_sk_c, cdr("inn3d_msgs/msg/Skeleton3DArray", frame["truth_skeletons"]))
        if args.bad:
            write(info_c, cdr("std_msgs/msg/String", {"data": "not a CameraInfo"}))
            write(chatter_c, cdr("std_msgs/msg/String", {"data": f"hello {i}"}))
            if i == 1:
                write(det_c, b"\x00\x01\x00\x00garbage")
        else:
            write(info_c, cdr("sensor_msgs/msg/CameraInfo", frame["camera_info"]))
        write(det_c, cdr("vision_msgs/msg/Detection2DArray", frame["detections"]))
        image = dict(frame["image"])
        if args.compressed:
            data = (args.frames / frame["png_file"]).read_bytes()
            write(image_c, cdr(image_type, {"header": image["header"], "format": "png", "data": list(data)}))
        else:
            image["data"] = list((args.frames / frame["data_file"]).read_bytes())
            write(image_c, cdr(image_type, image))
        t += 200_000_000
print(f"write_bag: {len(frames)} frames to {args.out} ({args.storage}, {args.distro}, {image_type})")
