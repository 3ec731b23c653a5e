"""The detector's contact sheet: every photo with its detections (`inn3d detect --json`), the
hand-drawn chair boxes of docs/photos/interior_chairs.json in white; prints how many of those
chairs a chair detection found (IoU >= 0.5).

    python detections_sheet.py DETECTIONS_JSON BOXES_JSON OUT.jpg [MATCHED_BOXES_JSON]

MATCHED_BOXES_JSON: BOXES_JSON with each found chair's box replaced by its detection's (the
hand-judged views kept), for sheet.py: the models on the detector's boxes.
"""

import json
import sys
from pathlib import Path

from PIL import Image, ImageDraw

TILE = 240
COLUMNS = 8
COLOURS = {"chair": (255, 60, 40), "couch": (40, 160, 255), "bed": (60, 220, 90), "dining table": (250, 200, 0), "car": (200, 80, 255)}


def iou(a, b):
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - w * h
    return w * h / union if union > 0 else 0.0


def main():
    detections, boxes, out = sys.argv[1:4]
    report = json.loads(Path(detections).read_text())
    spec = json.loads(Path(boxes).read_text())
    hand = {}
    for p in spec["photos"]:
        hand.setdefault(p["file"], []).append(p)
    matched = []
    tiles, found, total = [], 0, 0
    for entry in report["images"]:
        name = Path(entry["image"]).name
        photo = Image.open(entry["image"]).convert("RGB")
        scale = TILE / max(photo.width, photo.height)
        tile = Image.new("RGB", (TILE, TILE), (30, 30, 30))
        tile.paste(photo.resize((round(photo.width * scale), round(photo.height * scale))))
        draw = ImageDraw.Draw(tile)
        corners = []
        for d in entry["detections"]:
            x, y, w, h = d["box_xywh"]
            c = [x, y, x + w, y + h]
            corners.append((d["class"], c))
            colour = COLOURS.get(d["class"], (255, 255, 255))
            draw.rectangle([v * scale for v in c], outline=colour, width=2)
            draw.text((c[0] * scale + 3, c[1] * scale + 2), f"{d['class']} {d['score']:.2f}", fill=colour)
        for entry_box in hand.get(name, []):
            b = entry_box["box"]
            c = [b[0] * photo.width, b[1] * photo.height, b[2] * photo.width, b[3] * photo.height]
            total += 1
            best = max((iou(c, d), d) for cls, d in corners if cls == "chair") if any(cls == "chair" for cls, _ in corners) else (0.0, None)
            hit = best[0] >= 0.5
            found += hit
            if hit:
                d = best[1]
                box = [d[0] / photo.width, d[1] / photo.height, d[2] / photo.width, d[3] / photo.height]
                matched.append({**entry_box, "box": [round(v, 4) for v in box], "note": entry_box.get("note", "") + " (detector box)"})
            draw.rectangle([v * scale for v in c], outline=(255, 255, 255), width=1)
            print(f"{name}: hand-boxed chair {'found' if hit else 'MISSED'}")
        tiles.append(tile)
    rows = (len(tiles) + COLUMNS - 1) // COLUMNS
    sheet = Image.new("RGB", (COLUMNS * TILE, rows * TILE), (30, 30, 30))
    for i, t in enumerate(tiles):
        sheet.paste(t, ((i % COLUMNS) * TILE, (i // COLUMNS) * TILE))
    sheet.save(out, quality=85)
    if len(sys.argv) > 4:
        Path(sys.argv[4]).write_text(json.dumps({**spec, "photos": matched}, indent=1))
    print(f"{found} of {total} hand-boxed chairs found by a chair detection (IoU >= 0.5) -> {out}")


if __name__ == "__main__":
    main()
