"""Measures a model directory's float and int8 estimators on this CPU and records it in
model.json's graphs.keypoints.int8.measured (what `int8_estimator: auto` consults), each graph
forced: estimator PCK@0.1 on the held-out renders (`inn3d eval rendered`, test seed), and the
view right on the judged IKEA photos of its category (docs/photos/ikea_views.json, where there
are any). A measurement of the same set on the same kind of CPU replaces the old one.

    python measure.py --inn3d BIN --renders N [--ikea DIR] MODEL_DIR
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "photos"))
import ikea_views  # noqa: E402

VIEWS = Path(__file__).resolve().parents[2] / "docs" / "photos" / "ikea_views.json"


def cpu():
    """(int8 dot-product kind as model/src/infer/cpu.rs names it, `lscpu` model name and flags)."""
    info = open("/proc/cpuinfo").read()
    name = next((l.split(":", 1)[1].strip() for l in info.splitlines() if l.startswith("model name")), "unknown")
    flags = set(next((l.split(":", 1)[1].split() for l in info.splitlines() if l.startswith("flags")), []))
    shown = [f for f in ("sse4_1", "avx2", "avx512f", "avx512bw", "avx512_vnni", "avx_vnni") if f in flags]
    x86 = os.uname().machine in ("x86_64", "i686")
    dot = "not_x86" if not x86 else ("vnni" if {"avx512_vnni", "avx_vnni"} & flags else "saturating")
    return dot, f"{name} [{' '.join(shown)}]"


def estimator_pck(inn3d, model_dir, renders, mode):
    with tempfile.TemporaryDirectory() as work:
        out = os.path.join(work, "eval.json")
        subprocess.run([inn3d, "eval", "rendered", "--model", model_dir, "--count", str(renders), "--backend", "ort",
                        "--int8-estimator", mode, "--json", out], check=True, stdout=subprocess.DEVNULL)
        evaluation = json.load(open(out))["evaluation"]
    assert evaluation["estimator_int8"] == (mode == "true"), f"{model_dir}: --int8-estimator {mode} ran the other graph"
    return evaluation["estimator_pck"]


def views_right(inn3d, model_dir, ikea, mode):
    """(right, judged) on the judged IKEA photos of the model's category."""
    category = json.load(open(os.path.join(model_dir, "model.json")))["category"]
    views = json.loads(VIEWS.read_text())
    with tempfile.TemporaryDirectory() as work:
        answers = ikea_views.judge(inn3d, ikea, views, {category: model_dir}, work, mode)
    return sum(a["right"] for a in answers), len(answers)


def main():
    a = argparse.ArgumentParser()
    a.add_argument("--inn3d", required=True)
    a.add_argument("--renders", type=int, required=True)
    a.add_argument("--ikea", default=None, help="shared/data/ikea: also the view on its judged photos")
    a.add_argument("model_dir")
    args = a.parse_args()
    dot, name = cpu()
    measurements = [{
        "dot": dot, "cpu": name, "set": f"rendered PCK@0.1 ({args.renders} held-out renders)",
        "float": estimator_pck(args.inn3d, args.model_dir, args.renders, "false"),
        "int8": estimator_pck(args.inn3d, args.model_dir, args.renders, "true"),
    }]
    if args.ikea:
        (right_float, n), (right_int8, _) = (views_right(args.inn3d, args.model_dir, args.ikea, m) for m in ("false", "true"))
        if n:
            measurements.append({
                "dot": dot, "cpu": name, "set": f"view right on {n} judged IKEA photos (docs/photos/ikea_views.json)",
                "float": right_float / n, "int8": right_int8 / n,
            })
    path = os.path.join(args.model_dir, "model.json")
    model = json.load(open(path))
    int8 = model["graphs"]["keypoints"]["int8"]
    new = {(m["dot"], m["set"]) for m in measurements}
    int8["measured"] = [m for m in int8.get("measured", []) if (m["dot"], m["set"]) not in new] + measurements
    with open(path, "w") as f:
        f.write(json.dumps(model, indent=2, ensure_ascii=False) + "\n")
    for m in measurements:
        print(f"{args.model_dir}: {m['set']}: float {m['float']:.3f}, int8 {m['int8']:.3f} on {name}")


if __name__ == "__main__":
    main()
