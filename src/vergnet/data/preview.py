"""Look at a dataset: a grid of samples with their grasp rectangles, through the project's readers.

    python -m vergnet.data.preview --layout cornell --root PATH --out grid.png --num 16
    python -m vergnet.data.preview --synthetic --layout cornell --out grid.png --depth --also-real

Positive rectangles are green with yellow jaw edges (where the fingers are), negatives (``--negatives``)
red. ``--synthetic`` (without ``--root``) uses ``ensure_synthetic`` under ``data/synthetic``;
``--also-real`` appends the real samples of ``../shared/data/<layout>`` when that folder exists.
``--crop N`` zooms on an N px square around the grasps (Cornell objects are small in the frame).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from vergnet.data.formats import format_names, reader_for
from vergnet.data.sample import Sample, SampleRecord
from vergnet.data.synthetic import MANIFEST, ensure_synthetic
from vergnet.grasp import compose, scale_matrix, transform_grasps, translation_matrix
from vergnet.viz import GREEN, RED, YELLOW, colorize, draw_grasps, image_grid, save_png

PROJECT_ROOT = Path(__file__).resolve().parents[3]
REAL_ROOT = PROJECT_ROOT.parent / "shared" / "data"


def pick(records: list[SampleRecord], num: int) -> list[SampleRecord]:
    """``num`` records spread evenly over the list (all of them when there are fewer)."""
    if len(records) <= num:
        return list(records)
    return [records[i] for i in np.linspace(0, len(records) - 1, num).round().astype(int)]


def _descriptions(root: Path) -> dict[str, str]:
    """Image id -> 'family' / 'family, thin' for a synthetic dataset (from its manifest)."""
    manifest = root / MANIFEST
    if not manifest.is_file():
        return {}
    out = {}
    for entry in json.loads(manifest.read_text())["objects"]:
        text = entry["family"] + (", thin" if entry["thin"] else "")
        for stem in entry["images"]:
            out[stem] = text
    return out


def render_sample(
    sample: Sample, crop: int, tile: int, negatives: bool, depth: bool
) -> list[np.ndarray]:
    """Tiles for one sample: RGB with rectangles (and its colour-mapped depth) -> uint8 RGB."""
    h, w = sample.depth.shape
    grasps = sample.grasps
    if crop:
        size = min(crop, h, w)
        centre = grasps[:, :2].mean(0).tolist() if len(grasps) else [w / 2, h / 2]
        x0 = float(np.clip(centre[0] - size / 2, 0, w - size))
        y0 = float(np.clip(centre[1] - size / 2, 0, h - size))
    else:
        size, x0, y0 = max(h, w), 0.0, 0.0
    factor = tile / size
    matrix = compose(translation_matrix(-x0, -y0), scale_matrix(factor))
    out_size = (int(round(min(w - x0, size) * factor)), int(round(min(h - y0, size) * factor)))
    warp = matrix.numpy().astype(np.float64)
    rgb = cv2.warpAffine(sample.rgb, warp, out_size, flags=cv2.INTER_LINEAR)
    image = rgb
    if negatives and len(sample.negatives):
        image = draw_grasps(image, transform_grasps(sample.negatives.double(), matrix), RED, 1)
    image = draw_grasps(
        image, transform_grasps(grasps.double(), matrix), GREEN, 1, jaw_color=YELLOW
    )
    tiles = [image]
    if depth:
        d = cv2.warpAffine(sample.depth, warp, out_size, flags=cv2.INTER_NEAREST)
        low, high = np.percentile(d, [1, 99])
        tiles.append(colorize(d, float(low), float(high) + 1e-6, "viridis"))
    return tiles


def render_records(
    records: list[SampleRecord],
    layout: str,
    crop: int,
    tile: int,
    negatives: bool,
    depth: bool,
    prefix: str,
    root: Path,
) -> tuple[list[np.ndarray], list[str]]:
    load = reader_for(layout)[1]
    about = _descriptions(root)
    tiles, labels = [], []
    for record in records:
        sample = load(record)
        parts = render_sample(sample, crop, tile, negatives, depth)
        text = f"{prefix}{record.id} obj {record.object_id}"
        if record.id in about:
            text += f" {about[record.id]}"
        tiles += parts
        labels += [text] + [f"depth {sample.grasps.shape[0]}+/{sample.negatives.shape[0]}-"] * (
            len(parts) - 1
        )
    return tiles, labels


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--layout", choices=format_names(), default="cornell")
    parser.add_argument(
        "--root", type=Path, default=None, help="dataset folder (omit with --synthetic)"
    )
    parser.add_argument("--synthetic", action="store_true", help="use the cached synthetic dataset")
    parser.add_argument("--synthetic-root", type=Path, default=Path("data/synthetic"))
    parser.add_argument("--num-images", type=int, default=300, help="synthetic dataset size")
    parser.add_argument("--seed", type=int, default=0, help="synthetic dataset seed")
    parser.add_argument("--out", type=Path, default=Path("grid.png"))
    parser.add_argument("--num", type=int, default=16, help="samples to show")
    parser.add_argument(
        "--ncols", type=int, default=None, help="tiles per row (default 4, 8 with --depth)"
    )
    parser.add_argument(
        "--negatives", action="store_true", help="also draw negative rectangles (red)"
    )
    parser.add_argument("--depth", action="store_true", help="a depth tile beside each image")
    parser.add_argument(
        "--crop",
        type=int,
        default=0,
        help="zoom on an N px square around the grasps (0: whole frame)",
    )
    parser.add_argument("--tile", type=int, default=320, help="tile width, px")
    parser.add_argument(
        "--also-real", action="store_true", help="append real samples from --real-root"
    )
    parser.add_argument(
        "--real-root", type=Path, default=None, help=f"default: {REAL_ROOT}/<layout>"
    )
    args = parser.parse_args(argv)

    if args.root is None and not args.synthetic:
        parser.error("give --root PATH or --synthetic")
    root = args.root
    if root is None:
        root = ensure_synthetic(
            args.synthetic_root, layout=args.layout, num_images=args.num_images, seed=args.seed
        )
    discover = reader_for(args.layout)[0]
    records = discover(root)
    if not records:
        raise FileNotFoundError(f"{root}: no {args.layout} samples found")
    tiles, labels = render_records(
        pick(records, args.num),
        args.layout,
        args.crop,
        args.tile,
        args.negatives,
        args.depth,
        "",
        root,
    )
    per_sample = 2 if args.depth else 1
    ncols = args.ncols or 4 * per_sample
    if args.also_real:
        real_root = args.real_root or REAL_ROOT / args.layout
        if real_root.is_dir() and discover(real_root):
            while len(tiles) % ncols:  # start the real samples on a new row
                tiles.append(np.full_like(tiles[0], 255))
                labels.append("")
            real = pick(discover(real_root), max(ncols // per_sample, 1))
            more, more_labels = render_records(
                real,
                args.layout,
                args.crop,
                args.tile,
                args.negatives,
                args.depth,
                "real ",
                real_root,
            )
            tiles += more
            labels += more_labels
        else:
            print(f"--also-real: no {args.layout} samples under {real_root}, skipped")
    path = save_png(args.out, image_grid(tiles, ncols=ncols, labels=labels))
    print(f"{path}: {len(tiles)} tiles from {root}")
    return path


if __name__ == "__main__":
    main()
