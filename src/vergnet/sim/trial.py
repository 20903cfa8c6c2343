"""One trial: build the scene, observe it under the low-light condition, detect, grasp, record.

``TrialEngine`` lives in one process with one pybullet connection and one detector (anything with
``GraspDetector.detect``'s signature). ``run(job)`` returns the records of a job: one for a
single-object trial; one per attempt for a clutter scene, whose protocol is: grasp, remove what
was lifted, let the rest settle, repeat until the table is empty, 3 attempts in a row failed, or
``2 * objects + 2`` attempts were made.

The scene of a job depends only on (seed, job key): ``scene_rng(seed, key)``. So two models
run on the same seed see the same scenes, and their single-object trials (and the first attempt
of each clutter scene, ``pairable: true``) can be compared pair by pair (exact McNemar test). Later
clutter attempts depend on what the model did before and are not pairable.

Records (one JSON object per line of results.jsonl) carry: ``trial_key`` ("<object id>/<index>",
or "clutter/<scene>/<attempt>": unique per line), ``scene_key`` (the job's key: "<object
id>/<index>" or "clutter/<scene>"), ``attempt``, ``pairable``, ``seed``, ``scene``, ``object_id`` (the object
under the grasp centre, or the single scene's object), ``objects`` (the scene's), ``grasp_px``
(x, y, angle, opening, jaw, quality in frame pixels, or null), ``grasp_world`` (TCP, yaw, opening
in metres, or null), ``success``, ``outcome`` ("success" or the failure reason), ``failure``
(the reason or null), ``details`` (approach and closing measurements), ``crop_center``,
``mean_intensity`` (mean camera RGB in [0, 1]: the effective darkness), ``time_s`` (render,
network, physics, total; the runner moves it to timings.jsonl) and, for clutter, ``clutter``
(objects, removed, cleared, attempts).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from vergnet.data.lowlight import LowLightConfig
from vergnet.sim.camera import Camera, Frame, sensor_depth
from vergnet.sim.config import SimConfig
from vergnet.sim.grasping import execute_grasp, grasp_to_world, release
from vergnet.sim.gripper import Gripper
from vergnet.sim.heuristic import largest_blob
from vergnet.sim.lighting import observe
from vergnet.sim.scene import World, sample_scene, scene_rng
from vergnet.viz import GREEN, RED, YELLOW, draw_grasps, image_grid, save_png

MAX_FAILURES_IN_A_ROW = 3  # clutter protocol
OBSERVER_EYE = (0.0, -0.6, 0.4)  # m: panels show the end of a grasp from the side, where the
OBSERVER_TARGET = (0.0, 0.0, 0.12)  # lifted object is visible under the gripper


@dataclass(frozen=True)
class TrialJob:
    """``key``: the stable trial key; ``kind``: "single" | "clutter"; ``object_ids``: the
    scene's objects (one for single)."""

    key: str
    kind: str
    object_ids: tuple[str, ...]


def failure_image_name(key: str, attempt: int) -> str:
    return f"{key.replace('/', '_')}_a{attempt}.png"


def grasp_panel(
    camera_rgb: np.ndarray, views: list[tuple[str, np.ndarray]], row, success: bool, caption: str
) -> np.ndarray:
    """The frame the network saw with its rectangle, then ``views`` ((label, image): the grasp
    seen from the side, well lit), each at half size -> uint8 RGB."""
    color = GREEN if success else RED
    tiles = [draw_grasps(camera_rgb, row, color, 2, jaw_color=YELLOW)] if row is not None else [
        camera_rgb
    ]  # fmt: skip
    labels = [f"camera input: {caption}"]
    for label, image in views:
        tiles.append(image)
        labels.append(label)
    half = [cv2.resize(t, (t.shape[1] // 2, t.shape[0] // 2), interpolation=cv2.INTER_AREA)
            for t in tiles]  # fmt: skip
    return image_grid(half, labels=labels)


class TrialEngine:
    """Runs jobs in one process. ``crop``: "depth_center" (the centroid of the largest blob
    standing out of the table in the sensor's depth: label-free), "mask_center" (the same on the
    rendered object masks: an oracle segmentation) or "image_center". ``failure_dir`` / ``success_dir``: where the panels of failed / successful
    attempts go (None: none); ``closed_view``: panels also show the gripper just closed."""

    def __init__(
        self,
        config: SimConfig,
        lowlight: LowLightConfig,
        detector,
        seed: int,
        crop: str = "depth_center",
        failure_dir: Path | None = None,
        success_dir: Path | None = None,
        closed_view: bool = False,
    ):
        self.config = config
        self.lowlight = lowlight
        self.how = config.lighting.how
        self.detector = detector
        self.seed = int(seed)
        self.crop = crop
        self.failure_dir = Path(failure_dir) if failure_dir is not None else None
        self.success_dir = Path(success_dir) if success_dir is not None else None
        self.closed_view = closed_view
        self.world = World(config)
        self.gripper = Gripper(self.world.client, config.gripper, config.physics.time_step)
        self.observer = Camera(config.camera, OBSERVER_EYE, OBSERVER_TARGET)

    def close(self) -> None:
        self.world.close()

    # --- jobs ---------------------------------------------------------------------------------

    def run(self, job: TrialJob) -> list[dict]:
        rng = scene_rng(self.seed, job.key)
        spec = sample_scene(self.config, job.kind, list(job.object_ids), rng)
        start = time.perf_counter()
        self.world.build(spec)
        build_s = time.perf_counter() - start
        if job.kind == "single":
            record = self.attempt(job, 0, clean_up=False)  # the next job resets the world
            record["time_s"]["physics"] += build_s
            record["time_s"]["total"] += build_s
            return [record]
        records = []
        failures, limit = 0, 2 * len(job.object_ids) + 2
        while self.world.on_table() and failures < MAX_FAILURES_IN_A_ROW and len(records) < limit:
            record = self.attempt(job, len(records))
            failures = 0 if record["success"] else failures + 1
            records.append(record)
        records[0]["time_s"]["physics"] += build_s
        records[0]["time_s"]["total"] += build_s
        summary = {
            "objects": len(job.object_ids),
            "removed": sum(r["success"] for r in records),
            "cleared": not self.world.on_table(),
            "attempts": len(records),
        }
        for record in records:
            record["clutter"] = summary
        return records

    def attempt(self, job: TrialJob, attempt: int, clean_up: bool = True) -> dict:
        """Observe, detect, grasp once; then (``clean_up``) remove what was lifted, take the
        gripper away and let the rest settle; return the record."""
        world, cfg = self.world, self.config
        frame_key = f"{job.key}/{attempt}"
        t0 = time.perf_counter()
        rgb, frame = observe(world, self.lowlight, self.how, frame_key)
        depth = sensor_depth(frame.depth, cfg.camera, scene_rng(self.seed, frame_key, "depth"))
        t1 = time.perf_counter()
        detections = self._detect(rgb, depth, frame)
        t2 = time.perf_counter()
        best = detections.best if detections is not None else None
        row = best.as_row() if best is not None else None
        grasp = (
            grasp_to_world(row, depth, world.camera, cfg.gripper, cfg.motion)
            if row is not None
            else None
        )
        target = self._target(frame, row) if row is not None else None
        record = {
            "trial_key": job.key if job.kind == "single" else f"{job.key}/{attempt}",
            "scene_key": job.key,
            "attempt": attempt,
            "pairable": attempt == 0,
            "seed": self.seed,
            "scene": job.kind,
            "object_id": target if job.kind == "clutter" else job.object_ids[0],
            "objects": list(job.object_ids),
            "grasp_px": None if best is None else {k: round(v, 4) for k, v in vars(best).items()},
            "grasp_world": None if grasp is None else grasp.to_dict(),
            "crop_center": None if detections is None else list(detections.crop_center),
            "mean_intensity": round(float(rgb.mean()) / 255.0, 5),
        }
        views: list[tuple[str, np.ndarray]] = []
        panel_s = 0.0  # rendering and writing panels: counted as render time
        pictures = self.success_dir is not None or self.failure_dir is not None

        def closed() -> None:
            if pictures and self.closed_view:
                views.append(
                    ("gripper closed", self.observer.render(world.client, world.light).rgb)
                )

        if grasp is None:
            success, reason, details, physics_s = False, "no_grasp", {}, 0.0
        else:
            outcome = execute_grasp(world, self.gripper, grasp, cfg.motion, on_closed=closed)
            success, reason = outcome.success, outcome.reason
            details, physics_s = outcome.details(), outcome.physics_s
            panel_dir = self.success_dir if success else self.failure_dir
            if panel_dir is not None:
                t_end = time.perf_counter()
                end = self.observer.render(world.client, world.light).rgb
                views.append(("after lift + shake (side view)", end))
                panel_s += time.perf_counter() - t_end
            if clean_up:
                t_release = time.perf_counter()
                for body in outcome.held:
                    world.remove(body)
                release(world, self.gripper, cfg.physics.settle_time)
                physics_s += time.perf_counter() - t_release
        render_s = t1 - t0 + panel_s
        self.last_views = (rgb, views, row)  # for vergnet.sim.figure
        panel_dir = self.success_dir if success else self.failure_dir
        if panel_dir is not None:
            t_img = time.perf_counter()
            caption = f"{frame_key} {'success' if success else reason}"
            panel = grasp_panel(rgb, views, row, success, caption)
            save_png(panel_dir / failure_image_name(job.key, attempt), panel)
            render_s += time.perf_counter() - t_img
            if not success:
                record["failure_image"] = f"failures/{failure_image_name(job.key, attempt)}"
        record.update(
            success=bool(success),
            outcome="success" if success else reason,
            failure=None if success else reason,
            details=details,
            time_s={
                "render": round(render_s, 5),
                "network": round(t2 - t1, 5),
                "physics": round(physics_s, 5),
                "total": round(render_s + (t2 - t1) + physics_s, 5),
            },
        )
        return record

    # --- helpers ------------------------------------------------------------------------------

    def _detect(self, rgb: np.ndarray, depth: np.ndarray, frame: Frame):
        if not (depth > 0).any():
            return None
        crop = "image_center"
        if self.crop in ("depth_center", "mask_center"):
            # The crop centre: the centroid of the largest thing on the table, in the sensor's
            # depth (label-free) or in the rendered masks (an oracle segmentation). With one
            # object it is that object's; in clutter, not a point between two objects.
            mask = None
            if self.crop == "mask_center":
                mask = np.isin(frame.segmentation, list(self.world.objects))
            blob = largest_blob(depth, mask=mask)
            if blob is not None:
                ys, xs = np.nonzero(blob)
                crop = (float(xs.mean()), float(ys.mean()))
        return self.detector.detect(rgb, depth, top_k=1, depth_unit="m", crop=crop)

    def _target(self, frame: Frame, row) -> str | None:
        """The object under the grasp centre, else the one covering most of a small disc around
        it, else None (the grasp aims at the table)."""
        h, w = frame.segmentation.shape
        col, r = int(round(row[0])), int(round(row[1]))
        if not (0 <= col < w and 0 <= r < h):
            return None
        patch = frame.segmentation[max(r - 6, 0) : r + 7, max(col - 6, 0) : col + 7]
        ids = [b for b in patch.reshape(-1).tolist() if b in self.world.objects]
        if not ids:
            return None
        centre = int(frame.segmentation[r, col])
        body = centre if centre in self.world.objects else max(set(ids), key=ids.count)
        return self.world.objects[body]
