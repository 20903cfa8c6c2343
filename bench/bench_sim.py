"""Time of the simulated robot experiment, side by side in ONE run on ONE machine.

    python bench/bench_sim.py [--trials 10] [--scenes 3] [--ckpt A.ckpt --ckpt B.ckpt] [--quick]
                              [--out bench/results/sim-<date>.json]

Sections (printed as tables, written to JSON):

1. render: one ``ER_TINY_RENDERER`` frame at 640 x 480 (the D435-like camera) and at 300 x 300
   (the size the project's notes quote), same scene, interleaved.
2. trial: the time per single-object trial split into render (the camera frame and its low-light
   model), network (``GraspDetector.detect``: preprocessing, the grasp path, decoding) and physics
   (building and settling the scene, the approach, closing, lift, shake, hold), for each detector
   on the same trials (same seed): the checkpoints given with ``--ckpt`` (default: untrained
   VERGNet and GR-ConvNet at the CPU scale, width 0.5 and 112 px inputs: the time does not
   depend on the weights) and the network-free ``depth_blob`` reference.
3. dataset scene: the time per scene of ``vergnet.sim.dataset`` split into scene (build +
   settle), render and labels (candidate sampling + one simulated grasp per candidate).

One process, ``torch.set_num_threads(1)`` (as each simulation worker runs); detectors rotate
trial by trial so that they see the same background load. Tables give the median and the
inter-quartile range over trials.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import torch

from vergnet.data.lowlight import LowLightConfig
from vergnet.inference import GraspDetector
from vergnet.module import GraspModule
from vergnet.sim.camera import Camera
from vergnet.sim.config import CameraConfig, SimConfig
from vergnet.sim.dataset import SceneMaker, resolve_params
from vergnet.sim.heuristic import DepthBlobDetector
from vergnet.sim.protocol import Protocol, plan_jobs, select_objects
from vergnet.sim.scene import World, sample_scene, scene_rng
from vergnet.sim.trial import TrialEngine

NETS = {
    "vergnet": {"_target_": "vergnet.models.vergnet.VERGNet", "in_channels": 4, "channels": 16},
    "grconvnet": {
        "_target_": "vergnet.models.grconvnet.GRConvNet",
        "in_channels": 4,
        "channels": 16,
    },
}


def summarize(values: list[float]) -> dict:
    values = sorted(values)
    q = statistics.quantiles(values, n=4, method="inclusive") if len(values) > 1 else values * 3
    return {"median": statistics.median(values), "q25": q[0], "q75": q[2], "n": len(values)}


def untrained_detector(name: str) -> GraspDetector:
    module = GraspModule(net=NETS[name], model_name=name)
    return GraspDetector(module, modality="rgbd", input_size=112, crop_size=224, device="cpu")


def bench_render(config: SimConfig, repeats: int) -> dict:
    spec = sample_scene(config, "single", ["r905"], scene_rng(0, "bench"))
    times: dict[str, list[float]] = {"640x480": [], "300x300": []}
    with World(config) as world:
        world.build(spec)
        small = Camera(CameraConfig(width=300, height=300, fx=384.4, fy=384.4), world.camera.eye)
        for _ in range(repeats):
            for name, camera in (("640x480", world.camera), ("300x300", small)):
                start = time.perf_counter()
                camera.render(world.client, world.light)
                times[name].append(time.perf_counter() - start)
    return {name: summarize(values) for name, values in times.items()}


def bench_trials(config: SimConfig, detectors: dict, trials: int) -> dict:
    protocol = Protocol(num_objects=max(1, trials // 2 + trials % 2), trials_per_object=2)
    jobs = plan_jobs(protocol, select_objects(protocol, config), 0, config)[:trials]
    lowlight = LowLightConfig(mode="gamma", gamma=1.5, noise_std=0.03)
    engines = {name: TrialEngine(config, lowlight, det, seed=0) for name, det in detectors.items()}
    split: dict[str, dict[str, list[float]]] = {n: {} for n in engines}
    outcomes: dict[str, list[str]] = {n: [] for n in engines}
    for i, job in enumerate(jobs):
        names = list(engines)
        names = names[i % len(names) :] + names[: i % len(names)]  # rotate the order
        for name in names:
            record = engines[name].run(job)[0]
            outcomes[name].append(record["outcome"])
            for key, value in record["time_s"].items():
                split[name].setdefault(key, []).append(value)
    for engine in engines.values():
        engine.close()
    return {
        name: {
            **{key: summarize(values) for key, values in split[name].items()},
            "successes": sum(o == "success" for o in outcomes[name]),
            "trials": len(outcomes[name]),
        }
        for name in engines
    }


def bench_dataset(scenes: int, candidates: int) -> dict:
    params = resolve_params(num_images=scenes, candidates=candidates)
    out = Path(tempfile.mkdtemp(prefix="vergnet-bench-sim-"))
    maker = SceneMaker(params, out)
    rows = [maker.make(i) for i in range(scenes)]
    maker.world.close()
    shutil.rmtree(out, ignore_errors=True)
    split = {
        key: summarize([r["seconds_split"][key] for r in rows])
        for key in ("scene", "render", "labels")
    }
    return {
        "total": summarize([r["seconds"] for r in rows]),
        **split,
        "candidates_per_scene": candidates,
        "tried": sum(r["tried"] for r in rows),
        "kept": sum(r["positives"] for r in rows),
    }


def _ms(entry: dict) -> str:
    return f"{1000 * entry['median']:7.1f} ({1000 * (entry['q75'] - entry['q25']):5.1f})"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--scenes", type=int, default=3)
    parser.add_argument("--candidates", type=int, default=12)
    parser.add_argument("--renders", type=int, default=10)
    parser.add_argument("--ckpt", action="append", default=[], help="checkpoint(s) to time")
    parser.add_argument("--quick", action="store_true", help="2 trials, 1 scene, 2 renders")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.quick:
        args.trials, args.scenes, args.candidates, args.renders = 2, 1, 2, 2
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    config = SimConfig()
    detectors = {}
    if args.ckpt:
        for path in args.ckpt:
            detector = GraspDetector.from_checkpoint(path, device="cpu")
            detectors[f"{detector.info.get('model')}:{Path(path).name}"] = detector
    else:
        detectors = {name: untrained_detector(name) for name in NETS}
    detectors["depth_blob"] = DepthBlobDetector()

    started = time.perf_counter()
    result = {
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "machine": {
            "platform": platform.platform(),
            "python": sys.version.split()[0],
            "torch_threads": torch.get_num_threads(),
        },  # fmt: skip
        "render": bench_render(config, args.renders),
        "trial": bench_trials(config, detectors, args.trials),
        "dataset_scene": bench_dataset(args.scenes, args.candidates),
    }
    result["seconds"] = time.perf_counter() - started

    print("\nrender, one frame (ms, median (IQR))")
    for name, entry in result["render"].items():
        print(f"  {name:10s} {_ms(entry)}")
    print("\nsingle-object trial (ms per trial, median (IQR)), same trials for every detector")
    print(f"  {'detector':28s} {'render':>15s} {'network':>15s} {'physics':>15s} {'total':>15s}")
    for name, entry in result["trial"].items():
        cells = " ".join(_ms(entry[k]) for k in ("render", "network", "physics", "total"))
        print(f"  {name:28s} {cells}   ({entry['successes']}/{entry['trials']} successes)")
    d = result["dataset_scene"]
    print(
        f"\ndataset scene (s per scene, median): total {d['total']['median']:.2f} = scene "
        f"{d['scene']['median']:.2f} + render {d['render']['median']:.2f} + labels "
        f"{d['labels']['median']:.2f} ({d['candidates_per_scene']} simulated grasps per scene; "
        f"{d['kept']}/{d['tried']} kept)"
    )
    out = args.out or Path(__file__).parent / "results" / f"sim-{datetime.date.today()}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"\n{out} ({result['seconds']:.0f} s)")
    return result


if __name__ == "__main__":
    main()
