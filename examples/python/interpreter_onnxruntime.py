#!/usr/bin/env python3
"""Run an exported inn3d interpreter with nothing but onnxruntime, numpy and its model.json.

    python3 interpreter_onnxruntime.py MODEL_DIR HEATMAPS.safetensors OUT.json

HEATMAPS.safetensors is what `inn3d synth` writes (tensor "heatmaps", [count, K, H, W]).
For every sample it writes the predicted parameters, the 3D skeleton Y = sum_k alpha_k B_k in the
object frame, and its projection into the input plane (pixels, origin top-left), following the
conventions model.json states (camera Eq. 3, R = Rz(roll) Rx(elevation) Ry(azimuth)).
"""
import json
import struct
import sys

import numpy as np
import onnxruntime as ort


def read_safetensors(path):
    """The safetensors layout: u64 header length, JSON header, raw little-endian tensors."""
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    body = data[8 + n :]
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        assert info["dtype"] == "F32", info
        a, b = info["data_offsets"]
        out[name] = np.frombuffer(body[a:b], dtype="<f4").reshape(info["shape"])
    return out


def rotation(elevation, azimuth, roll):
    def rx(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    return rz(roll) @ rx(elevation) @ ry(azimuth)


def main(model_dir, heatmaps_path, out_path):
    contract = json.load(open(f"{model_dir}/model.json"))
    graph = contract["graphs"]["interpreter"]
    session = ort.InferenceSession(f"{model_dir}/{graph['file']}", providers=["CPUExecutionProvider"])
    heatmaps = read_safetensors(heatmaps_path)["heatmaps"].astype(np.float32)
    (params,) = session.run(["params"], {graph["inputs"][0]: heatmaps})
    bases = np.array(contract["base_shapes"])  # [K, 3, N]
    k = bases.shape[0]
    cx, cy = contract["crop"]["principal_point"]
    results = []
    for p in params.astype(np.float64):
        alpha, sincos, t, inv_f = p[:k], p[k : k + 6], p[k + 6 : k + 9], p[k + 9]
        elevation, azimuth, roll = (np.arctan2(sincos[2 * i], sincos[2 * i + 1]) for i in range(3))
        y = np.einsum("k,kan->an", alpha, bases)
        q = rotation(elevation, azimuth, roll) @ y + t[:, None]
        d = 1.0 + inv_f * q[2]
        x = np.stack([q[0] / d + cx, q[1] / d + cy])
        results.append(
            {
                "params": p.tolist(),
                "azimuth": float(azimuth),
                "keypoints_3d": y.tolist(),
                "keypoints_2d": x.tolist(),
            }
        )
    json.dump({"category": contract["category"], "names": contract["keypoint_names"], "samples": results}, open(out_path, "w"))


if __name__ == "__main__":
    main(*sys.argv[1:4])
