#!/usr/bin/env python3
"""An independent DDS peer for the interop test: Eclipse Cyclone DDS (PyPI `cyclonedds`).

Its types are generated here, not written by hand: the standard messages from the `.msg`
definitions that the PyPI `rosbags` typestore of the chosen distribution carries, vision_msgs
from msgs/tests/vision_msgs, and inn3d_msgs from our own msgs/ros/inn3d_msgs/msg/*.msg. Each
becomes a Cyclone IDL struct under its ROS 2 DDS type name (`pkg::msg::dds_::Name_`).

It publishes the frames of FRAMES_DIR/frames.json (Detection2DArray, then Image with the raw
rgb8 file) on `rt/detections` and `rt/image`, and prints every Skeleton3DArray and MarkerArray
it receives on `rt/skeletons` and `rt/markers` as one JSON line {"topic": ..., "msg": ...}
(field names as in the .msg files). It exits once every frame has both answers, or after
--timeout seconds.

    cyclone_peer.py --domain 63 --distro jazzy --frames DIR

With --stream it is a camera that is already running: it sends the frames over and over at
--rate from the start, matched or not, and prints one JSON line {"streaming": unix time} when
it starts and {"first_answer": unix time} at the first Skeleton3DArray it receives (the
start-up bench measures a node started in between), then exits. With --duration S it goes on
streaming for S seconds and then prints {"answers": N} (a node under a steady camera, for a
profile).
"""
import argparse
import dataclasses
import json
import pathlib
import sys
import time

import cyclonedds.idl.types as t
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import make_idl_struct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from rosbags.typesys.base import Nodetype

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "msgs/tests"))
from ros_types import typestore  # noqa: E402
BASE = {
    "bool": bool, "byte": t.uint8, "char": t.uint8, "int8": t.int8, "uint8": t.uint8,
    "int16": t.int16, "uint16": t.uint16, "int32": t.int32, "uint32": t.uint32,
    "int64": t.int64, "uint64": t.uint64, "float32": t.float32, "float64": t.float64, "string": str,
}


class IdlTypes:
    """Cyclone IDL structs made from a rosbags typestore's field definitions."""

    def __init__(self, store):
        self.store = store
        self.structs = {}

    def struct(self, ros_name):
        if ros_name not in self.structs:
            pkg, _, name = ros_name.split("/")
            fields = {f: self.field(kind, desc) for f, (kind, desc) in self.store.fielddefs[ros_name][1]}
            self.structs[ros_name] = make_idl_struct(name, f"{pkg}::msg::dds_::{name}_", fields)
        return self.structs[ros_name]

    def field(self, kind, desc):
        if kind == Nodetype.BASE:
            name, bound = desc
            return t.bounded_str[bound] if name == "string" and bound else BASE[name]
        if kind == Nodetype.NAME:
            return self.struct(desc)
        (inner_kind, inner_desc), length = desc
        inner = self.field(inner_kind, inner_desc)
        return t.array[inner, length] if kind == Nodetype.ARRAY else t.sequence[inner]

    def build(self, ros_name, value):
        """The struct of `ros_name` from the serde JSON of our Rust message."""
        args = {}
        for f, (kind, desc) in self.store.fielddefs[ros_name][1]:
            v = value[f]
            if kind == Nodetype.NAME:
                v = self.build(desc, v)
            elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and desc[0][0] == Nodetype.NAME:
                v = [self.build(desc[0][1], x) for x in v]
            args[f] = v
        return self.struct(ros_name)(**args)


def plain(value):
    """A received struct as JSON-ready data with the .msg field names."""
    if dataclasses.is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [plain(x) for x in value]
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    return value


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--distro", choices=["jazzy", "humble"], default="jazzy")
    ap.add_argument("--frames", type=pathlib.Path, required=True)
    ap.add_argument("--rate", type=float, default=2.0)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--stream", action="store_true")
    ap.add_argument("--duration", type=float, default=0.0)
    args = ap.parse_args()
    types = IdlTypes(typestore(args.distro))
    frames = json.loads((args.frames / "frames.json").read_text())

    dp = DomainParticipant(args.domain)
    sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    results = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100),
                  Policy.Durability.Volatile)

    def topic(name, ros_type):
        return Topic(dp, f"rt/{name}", types.struct(ros_type))

    image_w = DataWriter(dp, topic("image", "sensor_msgs/msg/Image"), sensor)
    det_w = DataWriter(dp, topic("detections", "vision_msgs/msg/Detection2DArray"), sensor)
    readers = {
        "skeletons": DataReader(dp, topic("skeletons", "inn3d_msgs/msg/Skeleton3DArray"), results),
        "markers": DataReader(dp, topic("markers", "visualization_msgs/msg/MarkerArray"), results),
    }
    deadline = time.monotonic() + args.timeout
    if args.stream:
        return stream(args, types, frames, image_w, det_w, readers["skeletons"], deadline)
    ends = [image_w, det_w, *readers.values()]
    while time.monotonic() < deadline and not all(
            (e.get_matched_subscriptions() if isinstance(e, DataWriter) else e.get_matched_publications())
            for e in ends):
        time.sleep(0.05)
    print(f"cyclone_peer: matched, sending {len(frames)} frames", file=sys.stderr, flush=True)
    time.sleep(0.5)  # volatile readers: let the matches settle on both sides before the first sample

    answered = {name: set() for name in readers}
    stamps = {(f["image"]["header"]["stamp"]["sec"], f["image"]["header"]["stamp"]["nanosec"]) for f in frames}

    def poll():
        for name, reader in readers.items():
            for sample in reader.take(N=100):
                stamp = sample.markers[0].header.stamp if name == "markers" and sample.markers else getattr(
                    sample, "header", None) and sample.header.stamp
                if stamp is not None:
                    answered[name].add((stamp.sec, stamp.nanosec))
                print(json.dumps({"topic": name, "msg": plain(sample)}), flush=True)

    for frame in frames:
        image = dict(frame["image"])
        image["data"] = list((args.frames / frame["data_file"]).read_bytes())
        det_w.write(types.build("vision_msgs/msg/Detection2DArray", frame["detections"]))
        image_w.write(types.build("sensor_msgs/msg/Image", image))
        until = time.monotonic() + 1.0 / args.rate
        while time.monotonic() < until:
            poll()
            time.sleep(0.01)
    while time.monotonic() < deadline and not all(stamps <= a for a in answered.values()):
        poll()
        time.sleep(0.02)
    poll()
    print(f"cyclone_peer: answered {[len(a & stamps) for a in answered.values()]} of {len(stamps)}",
          file=sys.stderr, flush=True)


def stream(args, types, frames, image_w, det_w, skeletons, deadline):
    """Sends the frames in a loop until the first answer (or the deadline)."""
    samples = []
    for frame in frames:
        image = dict(frame["image"])
        image["data"] = list((args.frames / frame["data_file"]).read_bytes())
        samples.append((types.build("vision_msgs/msg/Detection2DArray", frame["detections"]),
                        types.build("sensor_msgs/msg/Image", image)))
    print(json.dumps({"streaming": time.time()}), flush=True)
    next_frame, k, answers = time.monotonic(), 0, 0
    until = time.monotonic() + args.duration if args.duration > 0 else deadline
    while time.monotonic() < until:
        if time.monotonic() >= next_frame:
            det, image = samples[k % len(samples)]
            # Stamped now, as a camera does: the same few frames, sent over and over.
            now = time.time()
            for header in [det.header, image.header, *(d.header for d in det.detections)]:
                header.stamp.sec, header.stamp.nanosec = int(now), int((now % 1) * 1e9)
            det_w.write(det)
            image_w.write(image)
            k += 1
            next_frame += 1.0 / args.rate
        got = len(skeletons.take(N=10))
        if got and answers == 0:
            print(json.dumps({"first_answer": time.time(), "frames_sent": k}), flush=True)
            if args.duration <= 0:
                return
        answers += got
        time.sleep(0.002)
    if args.duration > 0:
        print(json.dumps({"answers": answers, "frames_sent": k}), flush=True)
        return
    print("cyclone_peer: no answer before the deadline", file=sys.stderr, flush=True)
    sys.exit(1)


if __name__ == "__main__":
    main()
