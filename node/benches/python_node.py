#!/usr/bin/env python3
"""The Python comparator of the `dds_latency` bench: the node a Python user would write for the
same work, so that the bench measures our lead instead of asserting it.

Eclipse Cyclone DDS (PyPI `cyclonedds`), onnxruntime and numpy, one WaitSet loop. It takes
`rt/image` (sensor_msgs/Image, rgb8) and `rt/detections` (vision_msgs/Detection2DArray), pairs
them by stamp, crops every box the way `model::crop` does (grown to the input plane's aspect,
bilinear with n×n averaging when shrinking, zeros outside), runs the model directory's
estimator (`keypoints.onnx`, or its int8 graph as the node runs it) on all crops of a frame in
one batch, decodes the heatmaps as `synth::heatmap::decode` does (Gaussian matched filter, sub-cell parabola peaks), runs
`interpreter.onnx`, builds the skeletons (Y = Σ alpha_k B_k, q = R·Y + T, paper Eq. 1 and 3)
and publishes `rt/keypoints`, `rt/skeletons` and `rt/markers` with the image's header. Without
CameraInfo, as in the bench, the pose is in crop units, like the node's.

Not done here that the node does: tracking, Detection3DArray, tf, diagnostics, per-message
validation. They cost the node little (its per-stage table), so the comparison leans, if at
all, in Python's favour.

    python_node.py --domain 71 --model models/chair [--threads 2] [--spinning]
"""
import argparse
import json
import math
import os
import pathlib
import sys

import numpy as np
import onnxruntime as ort
from cyclonedds.core import Policy, Qos, ReadCondition, SampleState, ViewState, InstanceState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests/peers"))
from cyclone_peer import IdlTypes, typestore  # noqa: E402


class Model:
    """A model directory: its contract (model.json) and both graphs in ONNX Runtime sessions."""

    def __init__(self, directory, threads, spinning):
        self.spec = json.loads((directory / "model.json").read_text())
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
        graphs = self.spec["graphs"]
        # The int8 estimator where model.json names one, else the float one: what the node runs
        # with `int8_estimator: true`. With `auto` (the node's default) the node may choose the
        # float graph on this CPU (its /diagnostics say which): set INN3D_PY_FLOAT_ESTIMATOR=1
        # to compare like with like then.
        int8 = graphs["keypoints"].get("int8")
        if os.environ.get("INN3D_PY_FLOAT_ESTIMATOR") == "1":
            int8 = None
        estimator = (int8 or graphs["keypoints"])["file"]
        self.keypoints = ort.InferenceSession(str(directory / estimator), options,
                                              providers=["CPUExecutionProvider"])
        self.interpreter = ort.InferenceSession(str(directory / graphs["interpreter"]["file"]), options,
                                                providers=["CPUExecutionProvider"])
        self.input_wh = (self.spec["input"]["width"], self.spec["input"]["height"])
        self.plane = self.spec["crop"]["plane_size"]
        self.heatmap_wh = (self.spec["heatmap"]["width"], self.spec["heatmap"]["height"])
        self.sigma = self.spec["heatmap"]["sigma"]
        self.bases = np.asarray(self.spec["base_shapes"], dtype=np.float64)  # [num_bases, 3, K]
        self.names = self.spec["keypoint_names"]
        self.edges = [i for e in self.spec["edges"] for i in e]
        radius = math.ceil(3 * self.sigma)
        d = np.arange(-radius, radius + 1)
        self.kernel = np.exp(-(d * d) / (2 * self.sigma ** 2)).astype(np.float32)


def crop(image, box, model):
    """One detection's crop as [3, h, w] floats in [0, 1] (model::crop::CropWindow::sample)."""
    cx, cy, w, h = box
    aspect = model.plane[0] / model.plane[1]
    w, h = (h * aspect, h) if w / h < aspect else (w, w / aspect)
    ow, oh = model.input_wh
    step = w / ow
    n = int(min(max(math.floor(step), 1), 4))
    x0, y0 = cx - w / 2, cy - h / 2
    sub = (np.arange(n) + 0.5) / n
    xs = (x0 + (np.arange(ow)[:, None] + sub[None, :]) * step - 0.5).ravel()
    ys = (y0 + (np.arange(oh)[:, None] + sub[None, :]) * step - 0.5).ravel()
    xf, yf = np.floor(xs), np.floor(ys)
    tx, ty = (xs - xf).astype(np.float32)[None, :, None], (ys - yf).astype(np.float32)[:, None, None]
    xi, yi = xf.astype(np.int64), yf.astype(np.int64)
    ih, iw = image.shape[:2]

    def texels(yy, xx):
        inside = ((yy >= 0) & (yy < ih))[:, None] & ((xx >= 0) & (xx < iw))[None, :]
        values = image[np.clip(yy, 0, ih - 1)[:, None], np.clip(xx, 0, iw - 1)[None, :]].astype(np.float32)
        return values * inside[:, :, None]

    top = texels(yi, xi) * (1 - tx) + texels(yi, xi + 1) * tx
    bottom = texels(yi + 1, xi) * (1 - tx) + texels(yi + 1, xi + 1) * tx
    samples = (top * (1 - ty) + bottom * ty).reshape(oh, n, ow, n, 3)  # [oh·n, ow·n, 3]
    # Summed in the crate's order and scaled by its float32 1 / (255 n²): the same floats, which
    # an int8 estimator needs (its input quantization rounds values that lie half-way).
    total = np.zeros((oh, ow, 3), np.float32)
    for sy in range(n):
        for sx in range(n):
            total += samples[:, sy, :, sx]
    pixels = total * (np.float32(1.0) / np.float32(255.0 * n * n))
    return pixels.transpose(2, 0, 1), (x0, y0, w / model.plane[0])


def decode(maps, model):
    """[K, h, w] heatmaps → input-plane points [K, 2] and scores (synth::heatmap::decode)."""
    k, h, w = maps.shape
    raw = np.where(np.isfinite(maps), maps, 0).astype(np.float32)
    r = len(model.kernel) // 2
    padded = np.pad(raw, ((0, 0), (0, 0), (r, r)))
    rows = sum(model.kernel[j] * padded[:, :, j:j + w] for j in range(len(model.kernel)))
    padded = np.pad(rows, ((0, 0), (r, r), (0, 0)))
    smooth = sum(model.kernel[j] * padded[:, j:j + h, :] for j in range(len(model.kernel)))
    best = smooth.reshape(k, -1).argmax(axis=1)
    row, col = best // w, best % w
    cell_w, cell_h = model.plane[0] / w, model.plane[1] / h
    points = np.stack([(col + 0.5) * cell_w, (row + 0.5) * cell_h], axis=1).astype(np.float64)

    def vertex(a, b, c):
        if not (a > 0 and b > 0 and c > 0):
            return 0.0
        la, lb, lc = math.log(a), math.log(b), math.log(c)
        bend = la - 2 * lb + lc
        return 0.0 if bend >= -1e-9 else min(max(0.5 * (la - lc) / bend, -0.5), 0.5)

    for i in range(k):
        m, (y, x) = smooth[i], (row[i], col[i])
        if 0 < x < w - 1:
            points[i, 0] += cell_w * vertex(m[y, x - 1], m[y, x], m[y, x + 1])
        if 0 < y < h - 1:
            points[i, 1] += cell_h * vertex(m[y - 1, x], m[y, x], m[y + 1, x])
    return points, raw[np.arange(k), row, col]


def rotation(params, nb):
    """R = Rz(roll)·Rx(elevation)·Ry(azimuth) from the sin/cos pairs (camera::rotation)."""
    se, ce, sa, ca, sr, cr = (params[nb + i] for i in range(6))
    e, a, r = math.atan2(se, ce), math.atan2(sa, ca), math.atan2(sr, cr)
    rx = np.array([[1, 0, 0], [0, math.cos(e), -math.sin(e)], [0, math.sin(e), math.cos(e)]])
    ry = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    rz = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
    return rz @ rx @ ry


def quaternion(m):
    """Rotation matrix → (x, y, z, w)."""
    w = math.sqrt(max(0.0, 1 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + m[0, 0] - m[1, 1] - m[2, 2])) / 2, m[2, 1] - m[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - m[0, 0] + m[1, 1] - m[2, 2])) / 2, m[0, 2] - m[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - m[0, 0] - m[1, 1] + m[2, 2])) / 2, m[1, 0] - m[0, 1])
    return x, y, z, w


class PythonNode:
    def __init__(self, args):
        self.model = Model(args.model, args.threads, args.spinning)
        self.types = IdlTypes(typestore("jazzy"))
        self.dp = DomainParticipant(args.domain)
        sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(2))
        results = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))

        def topic(name, ros_type):
            return Topic(self.dp, f"rt/{name}", self.types.struct(ros_type))

        self.images = DataReader(self.dp, topic("image", "sensor_msgs/msg/Image"), sensor)
        self.detections = DataReader(self.dp, topic("detections", "vision_msgs/msg/Detection2DArray"), sensor)
        self.keypoints_w = DataWriter(self.dp, topic("keypoints", "inn3d_msgs/msg/ObjectKeypointsArray"), results)
        self.skeletons_w = DataWriter(self.dp, topic("skeletons", "inn3d_msgs/msg/Skeleton3DArray"), results)
        self.markers_w = DataWriter(self.dp, topic("markers", "visualization_msgs/msg/MarkerArray"), results)
        self.waitset = WaitSet(self.dp)
        for reader in (self.images, self.detections):
            self.waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
        self.pending_images, self.pending_detections = {}, {}

    def spin(self):
        while True:
            self.waitset.wait(duration(milliseconds=200))
            for d in self.detections.take(N=8):
                self.pending_detections[(d.header.stamp.sec, d.header.stamp.nanosec)] = d
            for im in self.images.take(N=8):
                self.pending_images[(im.header.stamp.sec, im.header.stamp.nanosec)] = im
            for stamp in sorted(set(self.pending_images) & set(self.pending_detections)):
                self.on_frame(self.pending_images.pop(stamp), self.pending_detections.pop(stamp))
            # Keep what may still pair: the newest few of each.
            for pending in (self.pending_images, self.pending_detections):
                for stamp in sorted(pending)[:-4]:
                    del pending[stamp]

    def on_frame(self, image, detections):
        if image.encoding != "rgb8" or not detections.detections:
            return
        pixels = np.asarray(image.data, dtype=np.uint8).reshape(image.height, image.step)
        pixels = pixels[:, :3 * image.width].reshape(image.height, image.width, 3)
        m = self.model
        crops, windows = [], []
        for d in detections.detections:
            b = d.bbox
            c, window = crop(pixels, (b.center.position.x, b.center.position.y, b.size_x, b.size_y), m)
            crops.append(c)
            windows.append(window)
        batch = np.ascontiguousarray(np.stack(crops), dtype=np.float32)
        heatmaps = m.keypoints.run(["heatmaps"], {"image": batch})[0]
        params = m.interpreter.run(["params"], {"heatmaps": heatmaps})[0].astype(np.float64)
        nb = m.bases.shape[0]
        key_objects, skeletons, markers = [], [], []
        S = self.types.struct
        for i, d in enumerate(detections.detections):
            points, scores = decode(heatmaps[i], m)
            x0, y0, scale = windows[i]
            image_points = np.stack([x0 + points[:, 0] * scale, y0 + points[:, 1] * scale], axis=1)
            p = params[i]
            shape = np.tensordot(p[:nb], m.bases, axes=1)  # [3, K]
            r = rotation(p, nb)
            q = r @ shape + p[nb + 6:nb + 9, None]
            confidence = float(np.clip(scores, 0, 1).mean())
            centroid = q.mean(axis=1)
            qx, qy, qz, qw = quaternion(r)
            pts = [S("geometry_msgs/msg/Point")(x=float(a), y=float(b), z=float(c)) for a, b, c in q.T]
            bbox = d.bbox
            key_objects.append(S("inn3d_msgs/msg/ObjectKeypoints")(
                header=image.header, detection_id=d.id, category=m.spec["category"], names=m.names,
                points=[S("vision_msgs/msg/Point2D")(x=float(a), y=float(b)) for a, b in image_points],
                scores=[float(s) for s in scores], visible=[bool(s >= 0.1) for s in scores], bbox=bbox,
                confidence=confidence))
            covariance = [0.0] * 36
            pose = S("geometry_msgs/msg/Pose")(
                position=S("geometry_msgs/msg/Point")(x=centroid[0], y=centroid[1], z=centroid[2]),
                orientation=S("geometry_msgs/msg/Quaternion")(x=qx, y=qy, z=qz, w=qw))
            skeletons.append(S("inn3d_msgs/msg/Skeleton3D")(
                header=image.header, detection_id=d.id, category=m.spec["category"], names=m.names, points=pts,
                edges=m.edges, alpha=[float(a) for a in p[:nb]],
                pose=S("geometry_msgs/msg/PoseWithCovariance")(pose=pose, covariance=covariance),
                inv_focal=float(p[-1]), confidence=confidence, metric=False))
            diagonal = float(np.linalg.norm(q.max(axis=1) - q.min(axis=1)))
            markers.append(self.marker(image.header, 2 * i, 5, [pts[j] for j in m.edges], 0.02 * diagonal))
            markers.append(self.marker(image.header, 2 * i + 1, 7, pts, 0.04 * diagonal))
        self.keypoints_w.write(S("inn3d_msgs/msg/ObjectKeypointsArray")(header=image.header, objects=key_objects))
        self.skeletons_w.write(S("inn3d_msgs/msg/Skeleton3DArray")(header=image.header, skeletons=skeletons))
        self.markers_w.write(S("visualization_msgs/msg/MarkerArray")(markers=markers))

    def marker(self, header, marker_id, kind, points, size):
        """A visualization_msgs/Marker of `kind` (5: LINE_LIST, 7: SPHERE_LIST), as the node's."""
        S = self.types.struct
        point = S("geometry_msgs/msg/Point")
        return S("visualization_msgs/msg/Marker")(
            header=header, ns="inn3d/" + self.model.spec["category"], id=marker_id, type=kind, action=0,
            pose=S("geometry_msgs/msg/Pose")(position=point(x=0.0, y=0.0, z=0.0),
                                             orientation=S("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0)),
            scale=S("geometry_msgs/msg/Vector3")(x=size, y=size if kind == 7 else 0.0, z=size if kind == 7 else 0.0),
            color=S("std_msgs/msg/ColorRGBA")(r=0.1, g=0.6, b=1.0, a=1.0),
            lifetime=S("builtin_interfaces/msg/Duration")(sec=0, nanosec=500_000_000), frame_locked=False,
            points=points, colors=[], texture_resource="",
            texture=S("sensor_msgs/msg/CompressedImage")(header=header, format="", data=[]),
            uv_coordinates=[], text="", mesh_resource="",
            mesh_file=S("visualization_msgs/msg/MeshFile")(filename="", data=[]), mesh_use_embedded_materials=False)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--model", type=pathlib.Path, required=True)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--spinning", action="store_true")
    PythonNode(ap.parse_args()).spin()


if __name__ == "__main__":
    main()
