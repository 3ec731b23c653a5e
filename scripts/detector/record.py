"""Checks a converted detector against TensorFlow running the TF.js graph itself, records its
outputs on the test fixture, and writes its model.json.

    python record.py MODEL_JSON ONNX SIZE FIXTURE_PNG OUT_MODEL_JSON OUT_FIXTURE_JSON PROVENANCE_JSON

The fixture input is exact in every language: the PNG at the top-left of a SIZE x SIZE canvas of
zeros (no resampling), BGR, (v - mean) / std, NCHW.
"""

import hashlib
import json
import os
import sys

import numpy as np
import onnxruntime as ort
import tensorflow as tf
from PIL import Image

sys.path.insert(0, os.path.dirname(__file__))
from tfjs_to_onnx import graph_def, read_weights  # noqa: E402

MEAN = [103.53, 116.28, 123.675]
STD = [57.375, 57.12, 58.395]
STRIDES = [8, 16, 32]
BINS = 11
COCO = [
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat", "traffic light",
    "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat", "dog", "horse", "sheep", "cow",
    "elephant", "bear", "zebra", "giraffe", "backpack", "umbrella", "handbag", "tie", "suitcase", "frisbee",
    "skis", "snowboard", "sports ball", "kite", "baseball bat", "baseball glove", "skateboard", "surfboard",
    "tennis racket", "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple",
    "sandwich", "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair", "couch",
    "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse", "remote", "keyboard",
    "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book", "clock", "vase",
    "scissors", "teddy bear", "hair drier", "toothbrush",
]


def fixture_input(png, size):
    rgb = np.asarray(Image.open(png).convert("RGB"), np.float32)
    canvas = np.zeros((size, size, 3), np.float32)
    canvas[: rgb.shape[0], : rgb.shape[1]] = rgb
    x = (canvas[..., ::-1] - MEAN) / STD
    return x.transpose(2, 0, 1)[None].astype(np.float32)


def main():
    model_path, onnx_path, size, png, out_model, out_fixture, provenance_path = sys.argv[1:8]
    size = int(size)
    model_json = json.load(open(model_path))
    x = fixture_input(png, size)
    signature = model_json["signature"]
    input_name = next(iter(signature["inputs"]))
    outputs = sorted(signature["outputs"])

    session = ort.InferenceSession(onnx_path)
    got = dict(zip([o.name for o in session.get_outputs()], session.run(None, {input_name: x})))

    gd = graph_def(model_json, read_weights(model_json, os.path.dirname(model_path)), size)
    with tf.Graph().as_default() as g:
        tf.graph_util.import_graph_def(gd, name="")
        with tf.compat.v1.Session(graph=g) as s:
            reference = dict(zip(outputs, s.run(outputs, {input_name: x})))
    worst = max(float(np.abs(got[n] - reference[n]).max()) for n in outputs)
    print(f"ONNX Runtime against TensorFlow on the TF.js graph: max |difference| {worst:.2e}")
    if worst > 1e-3:
        raise SystemExit("the converted graph disagrees with the original")

    levels = []
    for stride in STRIDES:
        cells = (size // stride) ** 2
        scores = next(n for n in outputs if got[n].shape == (1, cells, len(COCO)))
        boxes = next(n for n in outputs if got[n].shape == (1, cells, 4 * BINS))
        levels.append({"stride": stride, "scores": scores, "boxes": boxes})

    fixture = {"about": "outputs of models/detector on the fixture input (record.py), per output: shape, sum, the "
                        "largest values with their flat indices", "image": png.split("/")[-1], "outputs": {}}
    for n in outputs:
        flat = got[n].ravel()
        top = np.argsort(-flat)[:8]
        fixture["outputs"][n] = {"shape": list(got[n].shape), "sum": float(flat.astype(np.float64).sum()),
                                 "top": [[int(i), float(flat[i])] for i in top]}
    json.dump(fixture, open(out_fixture, "w"), indent=1)

    provenance = json.load(open(provenance_path))
    provenance["onnx_sha256"] = hashlib.sha256(open(onnx_path, "rb").read()).hexdigest()
    provenance["max_difference_to_tensorflow"] = worst
    detector = {
        "format": "inn3d-detector",
        "format_version": 1,
        "network": f"NanoDet-m (RangiLyu/nanodet): ShuffleNetV2 1.0x, PAN, GFL head; COCO 2017, 80 classes; trained at 416x416, run at {size}x{size}",
        "file": onnx_path.split("/")[-1],
        "input": {
            "name": input_name, "size": [size, size], "layout": "NCHW", "channels": "BGR",
            "mean": MEAN, "std": STD,
            "letterbox": "the image scaled to fit, at the top-left, zero pixels around (before the mean and std)",
        },
        "levels": levels,
        "scores": "per class, after a sigmoid (inside the graph)",
        "box_bins": BINS,
        "box_bins_note": "per side, a distribution over distances 0..bins-1 in strides (GFL): the distance is its expectation after a softmax",
        "centre_offset": 0.5,
        "centre_offset_note": "cell centres at (i + 0.5) * stride: measured by mirroring 39 photos, decoded with 0 the boxes of a mirrored photo ended 7.9, 17.3 and 33.7 px off at strides 8, 16, 32 (one stride)",
        "classes": COCO,
        "provenance": provenance,
    }
    json.dump(detector, open(out_model, "w"), indent=1)
    print(f"{out_model}: sha256 of {detector['file']} {provenance['onnx_sha256']}")


if __name__ == "__main__":
    main()
