"""How well the batch's labels match the look (not a test).

    .venv/bin/python bench/bench_labels.py [--size 192] [--samples 8] [--seed 2]
        [--input blend_fixtures/suzanne_tri.blend] [--types laceration,abrasion] [--level 4]
        [--regions any]

One batch job (``--random`` one wound per type, on Suzanne by default), then, from its saved
file, the label pass by the mesh outline alone (``W_mask`` >= 0.5, interpolated: the batch's
labels before they followed the material's cover) and over the wounds' whole tagged faces, and
the same camera without the wounds (``wound.remove_wound``). Per pixel the CIE76 colour
difference between the wounded and the unwounded render; printed: labelled pixels, and the
share of them that differs visibly (dE > 2), for the batch's labels, the outline and the whole
footprint; and the share of the visibly changed pixels that is labelled.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pathlib
import runpy
import subprocess
import sys
import tempfile

import bpy
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
load_addon = runpy.run_path(str(ROOT / "addon" / "batching" / "loader.py"))["load_addon"]


def lab(rgb):
    c = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = c @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 216 / 24389, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
    return np.stack(
        [116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], -1
    )


def read_rgb(path) -> np.ndarray:
    img = bpy.data.images.load(str(path), check_existing=False)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[::-1, :, :3].astype(np.float64)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--size", type=int, default=192)
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--input", default=str(ROOT / "blend_fixtures" / "suzanne_tri.blend"))
    p.add_argument("--types", default="laceration,abrasion")
    p.add_argument("--level", type=int, default=4)
    p.add_argument("--regions", default="any", help="where the wounds go (Suzanne: no face)")
    args = p.parse_args(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else None)
    d = pathlib.Path(tempfile.mkdtemp(prefix="bench_labels_"))
    cmd = [sys.executable, str(ROOT / "addon" / "batch.py"),
           "--input", args.input, "--random", str(len(args.types.split(","))),
           "--seed", str(args.seed), "--type", args.types, "--level", str(args.level),
           "--regions", args.regions,
           "--output", str(d / "o.blend"), "--render", str(d / "after.png"),
           "--instances", str(d / "i.png"), "--meta", str(d / "m.json"),
           "--resolution", str(args.size), "--samples", str(args.samples)]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True)
    meta = json.loads((d / "m.json").read_text())
    addon = load_addon()  # registered by the loader
    render = importlib.import_module(f"{addon.__name__}.batching.render")
    wound = importlib.import_module(f"{addon.__name__}.wound")
    placement = importlib.import_module(f"{addon.__name__}.batching.placement")
    bpy.ops.wm.open_mainfile(filepath=str(d / "o.blend"))
    obj = bpy.data.objects[meta["object"]]
    me = obj.data
    faces = np.zeros(len(me.polygons), np.int32)
    for w in meta["wounds"]:
        lv = np.empty(len(me.polygons), np.int32)
        me.attributes[f"{w['name']}_level"].data.foreach_get("value", lv)
        faces[lv >= 0] = w["mask_value"]
    with render.label_pass(obj, faces, None, "labels"):
        render.render_to(str(d / "foot.exr"), False)
    footprint = np.rint(render.read_float_image(str(d / "foot.exr"))[..., 0]).astype(int)
    with render.label_pass(obj, faces, None, "labels", placement.wound_mask(obj, meta["wounds"])):
        render.render_to(str(d / "outline.exr"), False)
    outline = np.rint(render.read_float_image(str(d / "outline.exr"))[..., 0]).astype(int)
    for w in meta["wounds"]:
        wound.remove_wound(obj, w["name"])
    render.render_to(str(d / "before.png"), False)
    after, before = read_rgb(d / "after.png"), read_rgb(d / "before.png")
    de = np.linalg.norm(lab(after) - lab(before), axis=-1)
    inst = _read_grey16(d / "i.png")
    changed = de > 2.0
    rows = [
        ("the batch's (the material's cover)", inst > 0),
        ("mesh outline (W_mask >= 0.5)", outline > 0),
        ("whole footprint", footprint > 0),
    ]
    print(f"| labels ({args.size} px, {args.samples} samples, seed {args.seed}) | labelled px "
          "| of them dE > 2 | changed px labelled |")  # fmt: skip
    print("|---|---|---|---|")
    for name, lab_mask in rows:
        n = int(lab_mask.sum())
        shows = changed[lab_mask].mean() if n else 0.0
        caught = lab_mask[changed].mean() if changed.any() else 0.0
        print(f"| {name} | {n} | {shows:.1%} | {caught:.1%} |")
    for w in meta["wounds"]:
        k = w["mask_value"]
        print(f"wound {k} ({w['type']}): labels {(inst == k).sum()} px, outline "
              f"{(outline == k).sum()} px, footprint {(footprint == k).sum()} px")  # fmt: skip
    print(f"files in {d}")


def _read_grey16(path) -> np.ndarray:
    import struct
    import zlib

    data = pathlib.Path(path).read_bytes()
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            w, h = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 2 * w + 1)[:, 1:]
    return (raw[:, 0::2].astype(int) << 8) | raw[:, 1::2]


if __name__ == "__main__":
    main()
