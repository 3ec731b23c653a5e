"""The view table of scripts/ikea-views: `inn3d predict` on every judged photo of
docs/photos/ikea_views.json (the whole photo as the box), each answer's azimuth judged against the
view class judged by eye, a per-category, per-view table, a JSON record and a contact sheet.

    python ikea_views.py --inn3d BIN --photos IKEA_DIR --views docs/photos/ikea_views.json \
        --json OUT.json --sheet OUT.png [--int8-estimator auto] chair=models/chair_photo ...

The sheet shows the photos, so it goes outside the repository (the IKEA photos are research data,
never committed); the JSON and the table carry only file names, views and answers.
"""

import argparse
import json
import subprocess
import tempfile
from collections import defaultdict
from pathlib import Path

from PIL import Image, ImageDraw

TILE = 160


def judged_azimuth(az, symmetry):
    """|azimuth|, folded into 0-90 degrees for a shape that looks the same from front and back."""
    return min(abs(az), 180 - abs(az)) if symmetry == 180 else abs(az)


def is_right(view, az, bands, symmetry):
    lo, hi = bands[view]
    if symmetry == 180:
        hi = min(hi, 90)
    return lo <= judged_azimuth(az, symmetry) <= hi


def predict(inn3d, model, photo, work, int8_estimator, extra=()):
    """The object's answer for the whole photo as its box."""
    w, h = Image.open(photo).size
    out = Path(work) / Path(model).name / photo.stem
    out.mkdir(parents=True, exist_ok=True)
    cmd = [inn3d, "predict", "--model", model, str(photo), "--out", str(out), "--bbox", f"0,0,{w},{h}",
           "--int8-estimator", int8_estimator, *extra]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    result = json.loads((out / f"{photo.stem}.json").read_text())
    return result, out / f"{photo.stem}_overlay.png"


def judge(inn3d, photos_dir, views, models, work, int8_estimator="auto", extra=()):
    """Per judged photo: category, view, azimuth, right or wrong, overlay; for categories with a model."""
    bands, symmetry = views["bands"], views.get("symmetry", {})
    answers = []
    for p in views["photos"]:
        if p["view"] is None or p["category"] not in models:
            continue
        result, overlay = predict(inn3d, models[p["category"]], Path(photos_dir) / "images" / p["file"], work,
                                  int8_estimator, extra)
        obj = result["objects"][0]
        az = obj["pose"]["azimuth_deg"]
        answers.append({
            "file": p["file"], "category": p["category"], "view": p["view"], "azimuth_deg": round(az, 1),
            "right": is_right(p["view"], az, bands, symmetry.get(p["category"])),
            "confidence": round(obj["confidence"], 3), "estimator_graph": result["estimator_graph"],
            "view_margin": obj.get("view_margin"),
            "overlay": str(overlay),
        })
    return answers


def table(answers, views_order):
    """Markdown: one row per category, one column per view, `right / judged`."""
    counts = defaultdict(lambda: [0, 0])
    for a in answers:
        for key in ((a["category"], a["view"]), (a["category"], "all")):
            counts[key][0] += a["right"]
            counts[key][1] += 1
    categories = sorted({a["category"] for a in answers})
    columns = [v for v in views_order if any((c, v) in counts for c in categories)] + ["all"]
    lines = ["| category | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    for c in categories:
        cells = []
        for v in columns:
            right, n = counts.get((c, v), (0, 0))
            cells.append(f"{right} / {n} ({100 * right / n:.0f} %)" if n else "–")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def sheet(answers, out):
    columns = 8
    rows = (len(answers) + columns - 1) // columns
    img = Image.new("RGB", (columns * TILE, rows * (TILE + 28)), "white")
    d = ImageDraw.Draw(img)
    for i, a in enumerate(answers):
        x, y = (i % columns) * TILE, (i // columns) * (TILE + 28)
        tile = Image.open(a["overlay"]).convert("RGB")
        tile.thumbnail((TILE, TILE))
        img.paste(tile, (x, y))
        colour = "green" if a["right"] else "red"
        d.text((x + 2, y + TILE + 1), f"{a['category']} {a['view']}", fill="black")
        d.text((x + 2, y + TILE + 13), f"az {a['azimuth_deg']:.0f} {'right' if a['right'] else 'wrong'}", fill=colour)
    img.save(out)


def write_block(page, json_path, markdown, answers):
    """Replaces the page's block between `<!-- ikea-views` and `<!-- end ikea-views -->`."""
    text = page.read_text()
    start, end = text.index("<!-- ikea-views"), text.index("<!-- end ikea-views -->")
    graphs = sorted({a["estimator_graph"] for a in answers})
    block = (f"<!-- ikea-views {json_path} (scripts/ikea-views writes it) -->\n"
             f"View right on {len(answers)} judged IKEA photos (estimator graph: {', '.join(graphs)}):\n\n{markdown}\n")
    page.write_text(text[:start] + block + text[end:])


def main():
    a = argparse.ArgumentParser()
    a.add_argument("--inn3d", required=True)
    a.add_argument("--photos", required=True)
    a.add_argument("--views", required=True)
    a.add_argument("--json", required=True)
    a.add_argument("--sheet", required=True)
    a.add_argument("--int8-estimator", default="auto")
    a.add_argument("--predict-arg", action="append", default=[], help="a further `inn3d predict` argument")
    a.add_argument("--page", help="a Markdown page whose `<!-- ikea-views -->` block gets the table")
    a.add_argument("models", nargs="+", help="CATEGORY=MODEL_DIR")
    args = a.parse_args()
    views = json.loads(Path(args.views).read_text())
    models = dict(m.split("=", 1) for m in args.models)
    with tempfile.TemporaryDirectory() as work:
        answers = judge(args.inn3d, args.photos, views, models, work, args.int8_estimator, args.predict_arg)
        sheet(answers, args.sheet)
    markdown = table(answers, list(views["bands"]))
    for answer in answers:
        del answer["overlay"]
    record = {"views": args.views, "models": models, "int8_estimator": args.int8_estimator,
              "predict_args": args.predict_arg, "table": markdown,
              "answers": answers}
    Path(args.json).write_text(json.dumps(record, indent=1) + "\n")
    if args.page:
        write_block(Path(args.page), args.json, markdown, answers)
    print(markdown)
    print(f"\n{len(answers)} judged photos -> {args.json}; sheet (not for the repository) -> {args.sheet}")


if __name__ == "__main__":
    main()
