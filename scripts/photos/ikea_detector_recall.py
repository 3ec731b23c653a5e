"""Detector recall on the judged IKEA photos (docs/photos/ikea_views.json): each photo is
cropped around one object, so its box is the whole photo. An object is found when a detection
of its COCO class overlaps the whole photo with IoU >= 0.5; every other box of that class is
counted as a false one.

    inn3d detect DIR_OF_THE_JUDGED_PHOTOS --score S --json DETECTIONS.json
    python ikea_detector_recall.py docs/photos/ikea_views.json DETECTIONS.json [...]
"""

import json
import os
import sys
from collections import defaultdict

COCO = {"chair": "chair", "sofa": "couch", "table": "dining table", "bed": "bed"}


def iou(a, b):
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    ix = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    iy = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = ix * iy
    return inter / (aw * ah + bw * bh - inter)


def table(views, detections):
    category = {p["file"]: p["category"] for p in views["photos"] if p["view"]}
    rows = defaultdict(lambda: [0, 0, 0])
    for image in detections["images"]:
        c = category[os.path.basename(image["image"])]
        whole = [0, 0, image["width"], image["height"]]
        mine = [d for d in image["detections"] if d["class"] == COCO[c]]
        found = any(iou(d["box_xywh"], whole) >= 0.5 for d in mine)
        row = rows[c]
        row[0] += 1
        row[1] += found
        row[2] += len(mine) - int(found)
    lines = [f"score >= {detections['options']['score_threshold']}:", "",
             "| category | photos | found (IoU >= 0.5 with the photo) | false boxes of its class per photo |",
             "|---|---|---|---|"]
    total = [0, 0, 0]
    for c, (n, found, false) in sorted(rows.items()):
        lines.append(f"| {c} | {n} | {found} ({100 * found / n:.0f} %) | {false / n:.2f} |")
        total = [t + v for t, v in zip(total, (n, found, false))]
    n, found, false = total
    lines.append(f"| all | {n} | {found} ({100 * found / n:.0f} %) | {false / n:.2f} |")
    return "\n".join(lines)


def main():
    views = json.load(open(sys.argv[1]))
    for path in sys.argv[2:]:
        print(table(views, json.load(open(path))))
        print()


if __name__ == "__main__":
    main()
