"""One simulated trial as a picture: what the camera saw (the quarter of the frame around the
predicted rectangle, full resolution), the gripper closed, the object lifted and shaken (side
views). The README's figure:

    python -m vergnet.sim.figure --ckpt <ckpt> --object r905 --trial 0 --gamma 1.5 \
        --out docs/figures/sim_trial.jpg

``--ckpt`` omitted: the network-free ``depth_blob`` detector. The trial is the one
``simulate.py`` runs for that object, index and seed (same scene).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2

from vergnet.data.lowlight import LowLightConfig
from vergnet.sim.config import SimConfig
from vergnet.sim.runner import make_detector
from vergnet.sim.trial import TrialEngine, TrialJob
from vergnet.viz import GREEN, RED, YELLOW, draw_grasps, image_grid


def trial_figure(
    out: Path, ckpt: str | None, object_id: str, trial: int, gamma: float, seed: int = 0
) -> dict:
    """Run the trial and write its panel to ``out`` (JPG or PNG by suffix); returns the record."""
    lowlight = LowLightConfig(mode="gamma", gamma=gamma, noise_std=0.03)
    detector = make_detector("checkpoint" if ckpt else "depth_blob", ckpt)
    with tempfile.TemporaryDirectory() as folder:
        engine = TrialEngine(
            SimConfig(), lowlight, detector, seed=seed, failure_dir=Path(folder),
            success_dir=Path(folder), closed_view=True,
        )  # fmt: skip
        job = TrialJob(f"{object_id}/{trial}", "single", (object_id,))
        record = engine.run(job)[0]
        engine.close()
    rgb, views, row = engine.last_views
    h, w = rgb.shape[:2]
    color = GREEN if record["success"] else RED
    drawn = draw_grasps(rgb, row, color, 2, jaw_color=YELLOW) if row is not None else rgb
    cx, cy = (row[0], row[1]) if row is not None else (w / 2, h / 2)
    x0 = int(min(max(cx - w / 4, 0), w / 2))  # the camera frame at full resolution, around
    y0 = int(min(max(cy - h / 4, 0), h / 2))  # the grasp: a quarter of the frame
    tiles = [drawn[y0 : y0 + h // 2, x0 : x0 + w // 2]]
    tiles += [
        cv2.resize(image, (w // 2, h // 2), interpolation=cv2.INTER_AREA) for _, image in views
    ]
    caption = f"camera, g = {gamma} ({record['trial_key']}: {record['outcome']})"
    labels = [caption] + [label for label, _ in views]
    panel = cv2.cvtColor(image_grid(tiles, labels=labels), cv2.COLOR_RGB2BGR)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, 85] if out.suffix.lower() in (".jpg", ".jpeg") else []
    if not cv2.imwrite(str(out), panel, params):
        raise OSError(f"{out}: cv2.imwrite failed")
    return record


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m vergnet.sim.figure", description=__doc__)
    parser.add_argument("--ckpt", default=None)
    parser.add_argument("--object", default="r905")
    parser.add_argument("--trial", type=int, default=0)
    parser.add_argument("--gamma", type=float, default=1.5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/figures/sim_trial.jpg"))
    args = parser.parse_args(argv)
    record = trial_figure(args.out, args.ckpt, args.object, args.trial, args.gamma, args.seed)
    print(f"{args.out}: {record['trial_key']} {record['outcome']}")


if __name__ == "__main__":
    main()
