#!/usr/bin/env python3
"""Unlabelled adaptation of a keypoint estimator to real photos by its batch-norm statistics
(AdaBN, Li et al. 2016): the estimator head's batch norm (`head.norm`, the one the export keeps
unfolded) normalises the backbone's features with the running mean and variance of the
*renders* it was trained on. Here they are replaced by the same statistics over crops of real
photos that no evaluation judges (the IKEA photos of `shared/data/ikea` that no `docs/photos/`
list names, of the model's category, cropped as the node crops: scripts/quantize/estimator.py).
No label is used. Writes a copy of the model directory with the adapted float graph (and
without the int8 graph, which was calibrated for the old one).

    head_norm_stats.py --photos IKEA_DIR --judged 'docs/photos/*.json' --category chair MODEL_DIR OUT_DIR
"""
import argparse
import csv
import json
import os
import shutil
import sys

import numpy as np
import onnx
import onnxruntime
from onnx import numpy_helper
from PIL import Image

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "quantize"))
from estimator import calibration_crops, judged_files  # noqa: E402


def main():
    a = argparse.ArgumentParser()
    a.add_argument("--photos", required=True)
    a.add_argument("--judged", action="append", default=[])
    a.add_argument("--category", required=True)
    a.add_argument("--momentum", type=float, default=1.0, help="1: the real statistics alone")
    a.add_argument("model_dir")
    a.add_argument("out_dir")
    args = a.parse_args()
    judged = judged_files(args.judged)
    rows = list(csv.DictReader(open(os.path.join(args.photos, "photos.csv"))))
    files = sorted(r["file"] for r in rows if r["file"] not in judged and r["category"] == args.category)
    paths = [os.path.join(args.photos, "images", f) for f in files]
    model = json.load(open(os.path.join(args.model_dir, "model.json")))
    graph = model["graphs"]["keypoints"]
    width, height = model["input"]["width"], model["input"]["height"]
    crops = calibration_crops(paths, width, height)

    proto = onnx.load(os.path.join(args.model_dir, graph["file"]))
    bn = next(n for n in proto.graph.node if n.op_type == "BatchNormalization")
    features = bn.input[0]
    probe = onnx.ModelProto()
    probe.CopyFrom(proto)
    probe.graph.output.append(onnx.helper.make_tensor_value_info(features, onnx.TensorProto.FLOAT, None))
    session = onnxruntime.InferenceSession(probe.SerializeToString(), providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name
    sums = sq = count = 0
    for c in crops:
        f = session.run([features], {name: c})[0].astype(np.float64)  # [1, C, H, W]
        sums = sums + f.sum(axis=(0, 2, 3))
        sq = sq + (f ** 2).sum(axis=(0, 2, 3))
        count += f.shape[0] * f.shape[2] * f.shape[3]
    mean = sums / count
    var = sq / count - mean ** 2
    inits = {i.name: i for i in proto.graph.initializer}
    old_mean = numpy_helper.to_array(inits[bn.input[3]])
    old_var = numpy_helper.to_array(inits[bn.input[4]])
    m = args.momentum
    new_mean = (m * mean + (1 - m) * old_mean).astype(np.float32)
    new_var = (m * var + (1 - m) * old_var).astype(np.float32)
    inits[bn.input[3]].CopyFrom(numpy_helper.from_array(new_mean, bn.input[3]))
    inits[bn.input[4]].CopyFrom(numpy_helper.from_array(new_var, bn.input[4]))
    shift = np.abs(new_mean - old_mean) / np.sqrt(old_var + 1e-5)
    print(f"{len(paths)} photos, {len(crops)} crops; mean moved by {shift.mean():.2f} sigma on average "
          f"(max {shift.max():.2f}); std ratio real/renders {np.sqrt(new_var / old_var).mean():.2f}")

    if os.path.exists(args.out_dir):
        shutil.rmtree(args.out_dir)
    shutil.copytree(args.model_dir, args.out_dir)
    onnx.save(proto, os.path.join(args.out_dir, graph["file"]))
    int8 = graph.pop("int8", None)
    if int8:
        os.remove(os.path.join(args.out_dir, int8["file"]))
    graph["adapted"] = (f"head.norm running statistics over {len(crops)} crops of {len(paths)} unjudged IKEA "
                        f"{args.category} photos (scripts/adapt/head_norm_stats.py, momentum {m})")
    with open(os.path.join(args.out_dir, "model.json"), "w") as f:
        f.write(json.dumps(model, indent=2, ensure_ascii=False) + "\n")


if __name__ == "__main__":
    main()
