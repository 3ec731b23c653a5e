"""Makes a model directory's int8 keypoint estimator: ONNX Runtime's static quantization (QDQ,
weights per output channel, uint8 activations, MinMax ranges) calibrated on real photos that no
evaluation judges, written as keypoints_int8.onnx and named in model.json's graphs.keypoints.int8
with the SHA-256 of the float graph it was made from (the Rust side runs it only while that
matches) and its scheme.

    python estimator.py --photos IKEA_DIR --judged 'docs/photos/*.json' [--scheme S] MODEL_DIR ...

Schemes (model.json's `scheme`; `int8_estimator: auto` reads it):
- u8s8_reduce_range (default): 7-bit int8 weights (`reduce_range=True`). x86 CPUs without VNNI
  sum u8 x s8 products pairwise in 16 bits (`vpmaddubsw`) and saturate with full 8-bit weights;
  7-bit weights cannot.
- u8u8: uint8 weights; ONNX Runtime's u8 x u8 kernels widen to 16 bits first.
- u8s8: full 8-bit weights (exact only on VNNI CPUs and off x86).

Calibration: every photo of IKEA_DIR/photos.csv (shared/data/ikea: real catalogue and room
photos, one object each) that no file matched by --judged lists, sorted, each photo taken twice:
whole (the box a detector would draw around the object) and with its box scaled by 0.8-1.2 and
shifted by up to 10 % (numpy PCG64, seed 0); grown to the input's aspect ratio with zeros outside
the photo, as the node crops (model/src/crop.rs), bilinear, RGB in [0, 1]. Deterministic.
"""

import argparse
import csv
import glob
import hashlib
import json
import os
import tempfile

import numpy as np
import onnxruntime
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
from onnxruntime.quantization.shape_inference import quant_pre_process
from PIL import Image

INT8_FILE = "keypoints_int8.onnx"
SCHEMES = {
    "u8s8_reduce_range": dict(weight_type=QuantType.QInt8, reduce_range=True),
    "u8u8": dict(weight_type=QuantType.QUInt8),
    "u8s8": dict(weight_type=QuantType.QInt8),
}


def judged_files(patterns):
    """Every photo file named by a judged-photo list (docs/photos/*.json)."""
    files = set()
    for pattern in patterns:
        for path in glob.glob(pattern):
            files.update(p["file"] for p in json.load(open(path))["photos"])
    return files


def calibration_photos(ikea_dir, judged):
    rows = list(csv.DictReader(open(os.path.join(ikea_dir, "photos.csv"))))
    photos = sorted(r["file"] for r in rows if r["file"] not in judged)
    if not photos:
        raise SystemExit(f"no unjudged photos in {ikea_dir}/photos.csv")
    assert not set(photos) & judged, "calibration photos must not be judged photos"
    return [os.path.join(ikea_dir, "images", f) for f in photos]


def crop(image, box, width, height):
    """The node's crop: `box` (x0, y0, x1, y1) grown about its centre to width:height, zeros
    outside the image."""
    x0, y0, x1, y1 = box
    cx, cy, bw, bh = (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0
    if bw / bh < width / height:
        bw = bh * width / height
    else:
        bh = bw * height / width
    region = (int(round(cx - bw / 2)), int(round(cy - bh / 2)), int(round(cx + bw / 2)), int(round(cy + bh / 2)))
    # PIL fills the part of a crop outside the image with zeros.
    out = image.crop(region).resize((width, height), Image.BILINEAR)
    return (np.asarray(out, np.float32) / 255.0).transpose(2, 0, 1)[None].copy()


def calibration_crops(paths, width, height):
    rng = np.random.default_rng(0)
    crops = []
    for path in paths:
        image = Image.open(path).convert("RGB")
        w, h = image.size
        crops.append(crop(image, (0, 0, w, h), width, height))
        s, dx, dy = rng.uniform(0.8, 1.2), rng.uniform(-0.1, 0.1) * w, rng.uniform(-0.1, 0.1) * h
        cx, cy = w / 2 + dx, h / 2 + dy
        crops.append(crop(image, (cx - s * w / 2, cy - s * h / 2, cx + s * w / 2, cy + s * h / 2), width, height))
    return crops


class Crops(CalibrationDataReader):
    def __init__(self, name, crops):
        self.batches = iter([{name: c} for c in crops])

    def get_next(self):
        return next(self.batches, None)


def quantize(model_dir, paths, scheme):
    json_path = os.path.join(model_dir, "model.json")
    model = json.load(open(json_path))
    graph = model["graphs"].get("keypoints")
    if graph is None:
        raise SystemExit(f"{model_dir}: no keypoint estimator")
    float_path = os.path.join(model_dir, graph["file"])
    width, height = model["input"]["width"], model["input"]["height"]
    crops = calibration_crops(paths, width, height)
    out = os.path.join(model_dir, INT8_FILE)
    with tempfile.TemporaryDirectory() as work:
        prepared = os.path.join(work, "prepared.onnx")
        quant_pre_process(float_path, prepared, skip_symbolic_shape=True)
        quantize_static(
            prepared, out, Crops(graph["inputs"][0], crops), quant_format=QuantFormat.QDQ, per_channel=True,
            activation_type=QuantType.QUInt8, **SCHEMES[scheme],
        )
    graph["int8"] = {
        "file": INT8_FILE,
        "source_sha256": hashlib.sha256(open(float_path, "rb").read()).hexdigest(),
        "method": f"onnxruntime.quantization {onnxruntime.__version__} (scripts/quantize-estimator): static, QDQ, "
                  f"{scheme} (uint8 activations), weights per output channel, MinMax ranges over {len(crops)} crops "
                  f"of the {len(paths)} IKEA photos (shared/data/ikea) that no docs/photos list judges (seed 0)",
        "scheme": scheme,
    }
    with open(json_path, "w") as f:
        f.write(json.dumps(model, indent=2, ensure_ascii=False) + "\n")
    digest = hashlib.sha256(open(out, "rb").read()).hexdigest()
    print(f"{out}: {scheme}, {os.path.getsize(out)} bytes, sha256 {digest}")


def main():
    a = argparse.ArgumentParser()
    a.add_argument("--photos", required=True, help="shared/data/ikea (photos.csv, images/)")
    a.add_argument("--judged", action="append", default=[], help="glob of judged-photo lists to keep out")
    a.add_argument("--scheme", choices=sorted(SCHEMES), default="u8s8_reduce_range")
    a.add_argument("model_dirs", nargs="+")
    args = a.parse_args()
    paths = calibration_photos(args.photos, judged_files(args.judged))
    for model_dir in args.model_dirs:
        quantize(model_dir, paths, args.scheme)


if __name__ == "__main__":
    main()
