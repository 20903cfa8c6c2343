"""``simulate(cfg)``: the robot experiment in simulation, everything ``src/simulate.py`` does.

1. Read the config: the ``sim`` node (protocol + ``SimConfig``), the top-level ``lowlight`` node
   (``LowLightConfig``), ``ckpt_path`` (or ``detector=depth_blob``, the network-free reference),
   ``seed``, ``out_dir``, ``overwrite``. Every problem stops here with a message naming the key:
   a missing checkpoint, an unknown scene type, an object id out of range, trials_per_object <= 0.
2. Refuse an output folder holding an earlier run's results (unless ``overwrite=true``).
3. Run the jobs (``vergnet.sim.protocol.plan_jobs``) in ``sim.workers`` processes (spawned; one
   pybullet DIRECT connection, one detector and ``torch.set_num_threads(1)`` each; the main
   process does the same with one worker). Jobs are independent and seeded by their key, results
   are written in job order: results.jsonl does not depend on the number of workers, and a seed
   reproduces it bit for bit on the CPU.
4. Append every record to results.jsonl as it arrives (flushed; its wall times go to
   timings.jsonl, so that results.jsonl is identical bit for bit for a seed), then write
   summary.json atomically, with ``"complete": true``, after the last one: an interrupted run
   leaves a partial results.jsonl and no summary. Failures get a panel under failures/.
   ``resume=true`` continues an interrupted run in the same out_dir (same settings, checked
   against run.json): finished jobs are kept, the rest run; the files come out the same as an
   uninterrupted run's.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import torch
from tqdm import tqdm

from vergnet.data.lowlight import LowLightConfig
from vergnet.io import atomic_write_text
from vergnet.sim.config import SimConfig, SimConfigError
from vergnet.sim.lighting import check_condition, condition
from vergnet.sim.objects import TEST_RANDOM, excluded
from vergnet.sim.protocol import Protocol, plan_jobs, select_objects, split_node
from vergnet.sim.summary import (
    RESULTS_FILE,
    SUMMARY_FILE,
    TIMINGS_FILE,
    code_version,
    read_results,
    summarize,
)
from vergnet.sim.trial import TrialEngine, TrialJob

log = logging.getLogger(__name__)

DETECTORS = ("checkpoint", "depth_blob")
HYDRA_ENTRIES = (".hydra",)  # what Hydra itself puts in a fresh run folder (plus *.log files)
RUN_FILE = "run.json"  # the run's description, written first: what resume=true checks
OWN_ENTRIES = (RESULTS_FILE, TIMINGS_FILE, SUMMARY_FILE, RUN_FILE, "failures")


@dataclass(frozen=True)
class Run:
    """One simulation run, fully resolved."""

    protocol: Protocol
    config: SimConfig
    lowlight: LowLightConfig
    seed: int
    out_dir: Path
    ckpt_path: str | None = None
    detector: str = "checkpoint"
    overwrite: bool = False
    resume: bool = False
    progress: bool = True


# --------------------------------------------------------------------------------------------
# Detectors (built in every process)
# --------------------------------------------------------------------------------------------


def make_detector(kind: str, ckpt_path: str | None):
    if kind == "depth_blob":
        from vergnet.sim.heuristic import DepthBlobDetector

        return DepthBlobDetector()
    from vergnet.inference import GraspDetector

    return GraspDetector.from_checkpoint(ckpt_path, device="cpu")


def describe_detector(kind: str, ckpt_path: str | None) -> dict:
    """The summary's model fields; loads the checkpoint once (so a bad one fails here)."""
    if kind == "depth_blob":
        return {
            "model": "depth_blob",
            "checkpoint": None,
            "modality": "depth",
            "enhancement_trained": False,
            "trained_on": None,
        }
    raw = torch.load(ckpt_path, map_location="cpu", weights_only=False)
    hparams = raw.get("hyper_parameters", {})
    data = raw.get("datamodule_hyper_parameters") or {}
    detector = make_detector(kind, ckpt_path)  # validates: the robot path loads it the same way
    enhancement = hparams.get("enhancement") or {}
    trained_on = {
        key: data.get(key)
        for key in ("format", "root", "synthetic", "lowlight", "input_size", "crop_size")
    }
    trained_on["eval_crop"] = data.get("eval_crop")
    trained_on["source"] = _training_source(data)
    return {
        "model": hparams.get("model_name"),
        "checkpoint": str(ckpt_path),
        "modality": detector.modality,
        "enhancement_trained": bool(enhancement.get("enabled", True))
        and bool(detector.has_enhancement),
        "trained_on": trained_on,
        "detector": detector.settings(),
    }


# --------------------------------------------------------------------------------------------
# Worker processes
# --------------------------------------------------------------------------------------------

_ENGINE: dict = {}


def _training_source(data: dict) -> str:
    """sim | synthetic | folder: what the checkpoint was trained on. A simulated set is one
    generated by vergnet.sim.dataset, through data=sim or by hand (its manifest says so)."""
    synthetic = data.get("synthetic")
    if isinstance(synthetic, dict) and synthetic.get("generator") == "sim":
        return "sim"
    manifest = Path(str(data.get("root") or "")) / "manifest.json"
    try:
        if json.loads(manifest.read_text()).get("generator") == "vergnet.sim.dataset":
            return "sim"
    except (OSError, ValueError, AttributeError):
        pass
    return "synthetic" if synthetic is not None else "folder"


def _engine_for(run: Run) -> TrialEngine:
    failures = run.out_dir / "failures" if run.protocol.save_failures else None
    return TrialEngine(
        run.config,
        run.lowlight,
        make_detector(run.detector, run.ckpt_path),
        seed=run.seed,
        crop=run.protocol.crop,
        failure_dir=failures,
    )


def _init_worker(run: Run) -> None:
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    _ENGINE["engine"] = _engine_for(run)


def _run_job(job: TrialJob) -> list[dict]:
    return _ENGINE["engine"].run(job)


def iter_records(run: Run, jobs: list[TrialJob]):
    """Yield each job's records, in job order, whatever the number of workers."""
    workers = min(run.protocol.workers, len(jobs))
    if workers <= 1:
        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # as in a worker: the network's sums come out the same
        engine = _engine_for(run)
        try:
            for job in jobs:
                yield engine.run(job)
        finally:
            engine.close()
            torch.set_num_threads(threads)
        return
    # spawn, not fork: a forked child can deadlock on a thread pool the parent started
    context = multiprocessing.get_context("spawn")
    with context.Pool(workers, initializer=_init_worker, initargs=(run,)) as pool:
        yield from pool.imap(_run_job, jobs, chunksize=1)


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------


def prepare_out_dir(out_dir: Path, overwrite: bool) -> None:
    """Refuse a folder holding anything but Hydra's own files, unless ``overwrite`` (which
    removes an earlier run's results.jsonl, summary.json and failures/)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    foreign = sorted(
        e.name
        for e in out_dir.iterdir()
        if e.name not in HYDRA_ENTRIES and not (e.is_file() and e.suffix == ".log")
    )
    if not foreign:
        return
    if not overwrite:
        raise FileExistsError(
            f"{out_dir}: output folder is not empty ({', '.join(foreign[:5])}"
            f"{' ...' if len(foreign) > 5 else ''}); pass overwrite=true to replace an earlier "
            "run's results, or choose another out_dir"
        )
    for name in foreign:
        path = out_dir / name
        if name not in OWN_ENTRIES:
            raise FileExistsError(
                f"{out_dir}: overwrite=true replaces only {', '.join(OWN_ENTRIES)}; "
                f"{name} is something else: choose another out_dir"
            )
        shutil.rmtree(path) if path.is_dir() else path.unlink()


def run_simulation(run: Run) -> dict:
    """Run every trial, write results.jsonl and summary.json into ``run.out_dir``; return the
    summary."""
    check_condition(run.lowlight, run.config.lighting.how)
    if run.detector not in DETECTORS:
        raise SimConfigError(f"detector must be one of {DETECTORS}, got {run.detector!r}")
    if run.detector == "checkpoint":
        if not run.ckpt_path:
            raise FileNotFoundError(
                "ckpt_path is missing: pass ckpt_path=<run>/checkpoints/<best>.ckpt "
                "(or detector=depth_blob for the network-free reference)"
            )
        if not Path(run.ckpt_path).is_file():
            raise FileNotFoundError(f"ckpt_path={run.ckpt_path}: no such checkpoint file")
    objects = select_objects(run.protocol, run.config)
    jobs = plan_jobs(run.protocol, objects, run.seed, run.config)
    model = describe_detector(run.detector, run.ckpt_path)
    header = {
        **model,
        "scene": run.protocol.scene,
        "objects": run.protocol.objects,
        "num_objects": len(objects),
        "trials_per_object": run.protocol.trials_per_object,
        "lowlight": condition(run.lowlight, run.config.lighting.how),
        "settings": {
            **run.config.to_dict(),
            "protocol": run.protocol.to_dict(),
            "object_list": objects,
            "split_rule": (
                f"test = random_urdfs {TEST_RANDOM.start:03d}-{TEST_RANDOM.stop - 1:03d} and "
                "duck, teddy; train = the rest of random_urdfs and mug, jenga"
            ),
            "excluded_objects": excluded(run.config.world.min_aspect),
            "pairing": (
                "the scene of a job depends only on (seed, trial_key): runs with the same seed "
                "are paired on trial_key (single trials, and the first attempt of each clutter "
                "scene: pairable=true)"
            ),
        },
        "seed": run.seed,
        "code_version": code_version(Path(__file__).resolve().parents[3]),
    }
    fingerprint = _fingerprint(header)
    if run.resume:
        records, timings = _resume_state(run.out_dir, fingerprint)
    else:
        prepare_out_dir(run.out_dir, run.overwrite)
        records, timings = [], []
        atomic_write_text(
            run.out_dir / RUN_FILE,
            json.dumps({"fingerprint": fingerprint, "header": header}, indent=1) + "\n",
        )
    finished = {r["scene_key"] for r in records}
    todo = [job for job in jobs if job.key not in finished]
    log.info(
        f"simulate: {len(jobs)} {run.protocol.scene} jobs ({len(jobs) - len(todo)} done before) on {len(objects)} "
        f"{run.protocol.objects} objects, {run.protocol.workers} worker(s), model "
        f"{model['model']}, lowlight {header['lowlight']}"
    )
    start = time.perf_counter()
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc=f"simulate {run.protocol.scene}",
               unit="job", disable=not run.progress)  # fmt: skip
    results_path, timings_path = run.out_dir / RESULTS_FILE, run.out_dir / TIMINGS_FILE
    mode = "a" if run.resume else "w"
    with open(results_path, mode, encoding="utf-8") as out, open(timings_path, mode) as times:
        for job_records in iter_records(run, todo) if todo else []:
            for record in job_records:
                # Wall times vary from run to run: they go to their own file, so that
                # results.jsonl is the same bit for bit for a seed, whatever the workers.
                timing = {"trial_key": record["trial_key"], "scene_key": record["scene_key"],
                          "attempt": record["attempt"], "time_s": record.pop("time_s")}  # fmt: skip
                out.write(json.dumps(record, sort_keys=True) + "\n")
                times.write(json.dumps(timing, sort_keys=True) + "\n")
                records.append(record)
                timings.append(timing)
            out.flush()
            times.flush()
            bar.update()
            bar.set_postfix(success=f"{sum(r['success'] for r in records)}/{len(records)}")
    bar.close()
    summary = summarize(records, header, timings)
    summary["wall_time_s"] = time.perf_counter() - start
    atomic_write_text(run.out_dir / SUMMARY_FILE, json.dumps(summary, indent=1) + "\n")
    log.info(
        f"simulate: {summary['num_successes']}/{summary['num_trials']} successes "
        f"({100 * summary['success_rate']:.1f} %, 95 % CI {100 * summary['success_ci95'][0]:.1f}"
        f"-{100 * summary['success_ci95'][1]:.1f}); {run.out_dir / SUMMARY_FILE}"
    )
    return summary


def _fingerprint(header: dict) -> str:
    """What must not change between an interrupted run and its resumption."""
    stable = {k: v for k, v in header.items() if k != "code_version"}
    return hashlib.sha1(json.dumps(stable, sort_keys=True, default=str).encode()).hexdigest()


def _resume_state(out_dir: Path, fingerprint: str) -> tuple[list[dict], list[dict]]:
    """The finished jobs' records and timings of an interrupted run in ``out_dir`` (the files
    are rewritten without a job cut off half-way); errors when there is nothing to resume."""
    if (out_dir / SUMMARY_FILE).is_file():
        raise FileExistsError(f"{out_dir}: the run is complete (summary.json): nothing to resume")
    if not (out_dir / RUN_FILE).is_file():
        raise FileNotFoundError(f"{out_dir}: no {RUN_FILE}: not a simulate.py run to resume")
    saved = json.loads((out_dir / RUN_FILE).read_text())
    if saved.get("fingerprint") != fingerprint:
        raise ValueError(
            f"{out_dir}: resume=true with other settings than the interrupted run "
            f"({RUN_FILE}): use the same command line, or a new out_dir"
        )
    results = out_dir / RESULTS_FILE
    records = read_results(results) if results.is_file() else []
    count: dict[str, int] = {}
    expected: dict[str, int] = {}  # records a job writes: 1, or a clutter scene's attempts
    for r in records:
        count[r["scene_key"]] = count.get(r["scene_key"], 0) + 1
        expected[r["scene_key"]] = (r.get("clutter") or {}).get("attempts", 1)
    complete = {key for key, n in count.items() if n == expected[key]}
    records = [r for r in records if r["scene_key"] in complete]
    timings_path = out_dir / TIMINGS_FILE
    lines = timings_path.read_text().splitlines() if timings_path.is_file() else []
    timings = []
    for line in lines:
        try:
            timing = json.loads(line)
        except json.JSONDecodeError:
            continue  # cut off mid-write
        if timing["scene_key"] in complete:
            timings.append(timing)
    atomic_write_text(results, "".join(json.dumps(r, sort_keys=True) + "\n" for r in records))
    atomic_write_text(timings_path, "".join(json.dumps(t, sort_keys=True) + "\n" for t in timings))
    return records, timings


def run_from_config(cfg) -> Run:
    """The composed Hydra config (simulate.yaml) -> ``Run``."""
    from omegaconf import OmegaConf

    node = {}
    for key in cfg:
        if key == "hydra":
            continue  # Hydra's own node (it resolves only inside a running job)
        value = cfg[key]
        node[key] = (
            OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value
        )
    protocol, config = split_node(node.get("sim"))
    model_key = node.get("model_key")
    if (
        model_key
        and not node.get("ckpt_path")
        and node.get("detector", "checkpoint") != "depth_blob"
    ):
        raise FileNotFoundError(  # experiment=robot_sim: ckpt_path is ${ckpts.${model_key}}
            f"ckpts.{model_key} is missing: pass ckpts.{model_key}=<run>/checkpoints/best.ckpt "
            f"(experiment={node.get('experiment_name')} runs one checkpoint per model)"
        )
    lowlight_node = node.get("lowlight")
    if lowlight_node is None:
        raise SimConfigError("lowlight: missing node (compose a preset: lowlight=g1.5)")
    return Run(
        protocol=protocol,
        config=config,
        lowlight=LowLightConfig.from_mapping(lowlight_node),
        seed=int(node.get("seed", 0)),
        out_dir=Path(node["out_dir"]),
        ckpt_path=node.get("ckpt_path"),
        detector=node.get("detector", "checkpoint"),
        overwrite=bool(node.get("overwrite", False)),
        resume=bool(node.get("resume", False)),
        progress=bool(node.get("progress", True)),
    )


def simulate(cfg) -> dict:
    """Hydra entry: ``run_simulation(run_from_config(cfg))``."""
    return run_simulation(run_from_config(cfg))
