"""The contact sheet of scripts/real-photos: `inn3d predict` per photo and model, then one row
per boxed object, one column per model (overlay cropped around the box, azimuth/elevation)."""

import argparse
import json
import subprocess
from collections import defaultdict
from pathlib import Path

from PIL import Image, ImageDraw

TILE = 200
# |azimuth| bands (degrees) in which an answer counts as the judged view class.
BANDS = {"front": (0, 45), "three-quarter": (10, 80), "side": (50, 130), "back": (135, 180)}


def main():
    a = argparse.ArgumentParser()
    a.add_argument("--inn3d", required=True)
    a.add_argument("--photos", required=True)
    a.add_argument("--boxes", required=True)
    a.add_argument("--work", required=True)
    a.add_argument("--out", required=True)
    a.add_argument("models", nargs="+", help="NAME=MODEL_DIR")
    args = a.parse_args()
    spec = json.loads(Path(args.boxes).read_text())
    models = [m.split("=", 1) for m in args.models]
    by_photo = defaultdict(list)
    for i, p in enumerate(spec["photos"]):
        by_photo[p["file"]].append(i)
    rows = []  # (photo, pixel box, note, [(overlay path, answer) per model])
    for file, indices in by_photo.items():
        photo = Path(args.photos) / file
        w, h = Image.open(photo).size
        boxes = []
        for i in indices:
            x0, y0, x1, y1 = spec["photos"][i]["box"]
            boxes.append([x0 * w, y0 * h, (x1 - x0) * w, (y1 - y0) * h])
        answers = []
        for name, model in models:
            out = Path(args.work) / name / Path(file).stem
            out.mkdir(parents=True, exist_ok=True)
            cmd = [args.inn3d, "predict", "--model", model, str(photo), "--out", str(out)]
            for b in boxes:
                cmd += ["--bbox", ",".join(f"{v:.0f}" for v in b)]
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            result = json.loads((out / f"{Path(file).stem}.json").read_text())
            answers.append((out / f"{Path(file).stem}_overlay.png", result))
        for j, i in enumerate(indices):
            rows.append((file, boxes[j], spec["photos"][i], [(o, r, j) for o, r in answers]))
    sheet = Image.new("RGB", (TILE * (len(models) + 1), (TILE + 30) * len(rows) + 30), "white")
    d = ImageDraw.Draw(sheet)
    for c, (name, _) in enumerate(models):
        d.text((TILE * (c + 1) + 6, 8), name, fill="black")
    d.text((6, 8), "photo (box)", fill="black")
    for r, (file, box, photo_spec, answers) in enumerate(rows):
        note = photo_spec["note"]
        y = 30 + r * (TILE + 30)
        x, yy, bw, bh = box
        pad = 0.15 * max(bw, bh)
        window = (x - pad, yy - pad, x + bw + pad, yy + bh + pad)
        photo = Image.open(Path(args.photos) / file).convert("RGB")
        tiles = [photo] + [Image.open(o).convert("RGB") for o, _, _ in answers]
        for c, t in enumerate(tiles):
            crop = t.crop(tuple(int(v) for v in window))
            crop.thumbnail((TILE, TILE))
            sheet.paste(crop, (c * TILE, y))
        d.text((6, y + TILE + 2), note[:38], fill="black")
        for c, (_, result, j) in enumerate(answers):
            d.text((TILE * (c + 1) + 6, y + TILE + 2), describe(result["objects"][j]), fill="black")
    sheet.save(args.out, quality=85) if args.out.endswith((".jpg", ".jpeg")) else sheet.save(args.out)
    print(f"{len(rows)} objects x {len(models)} models -> {args.out}")
    print()
    print(f"| {spec.get('category', 'object')} | judged view | " + " | ".join(name for name, _ in models) + " |")
    print("|---|---|" + "---|" * len(models))
    right = [0] * len(models)
    judged = 0
    folded = spec.get("symmetry") == 180
    for file, _, photo_spec, answers in rows:
        view = photo_spec.get("view")
        cells = []
        for c, (_, result, j) in enumerate(answers):
            az = result["objects"][j]["pose"]["azimuth_deg"]
            # A shape that looks the same from the front and the back (a table) is judged on the
            # azimuth folded into 0-90 degrees.
            judged_az = min(abs(az), 180 - abs(az)) if folded else abs(az)
            ok = view is not None and BANDS[view][0] <= judged_az <= BANDS[view][1]
            right[c] += ok
            cells.append(f"{az:.0f}° {'right' if ok else ('–' if view is None else 'wrong')}")
        judged += view is not None
        print(f"| {photo_spec['note']} | {view or 'unclear (not judged)'} | " + " | ".join(cells) + " |")
    print(f"| **viewpoint right** | {judged} judged | " + " | ".join(f"**{n} / {judged}**" for n in right) + " |")


def describe(obj):
    pose = obj["pose"]
    return f"az {pose['azimuth_deg']:.0f}, {pose['above_horizon_deg']:.0f} above, conf {obj['confidence']:.2f}"


if __name__ == "__main__":
    main()
