"""The experiment's protocol keys (which objects, how many trials, workers) and the trial plan.

The ``sim`` config node holds these keys next to the ``SimConfig`` parts (camera, lighting,
gripper, motion, physics, world)::

    sim.scene=single|clutter  sim.objects=test|train  sim.num_objects=20  sim.trials_per_object=10
    sim.clutter_scenes=10  sim.object_ids=[duck,r905]  sim.workers=2  sim.crop=depth_center
    sim.save_failures=true

Objects: the first ``num_objects`` of the split's catalogue list (``vergnet.sim.objects``), or
exactly ``object_ids`` (which must belong to the split). Jobs: single -> one per (object, trial
index), keyed "<object id>/<index>"; clutter -> ``clutter_scenes`` scenes keyed "clutter/<k>",
each with 3-6 objects (``world.clutter_count``) drawn from the selected objects by
``scene_rng(seed, "clutter/<k>", "objects")``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

from vergnet.sim.config import CROPS, OBJECT_SPLITS, SCENE_KINDS, SimConfig, SimConfigError
from vergnet.sim.objects import catalogue, excluded
from vergnet.sim.scene import scene_rng
from vergnet.sim.trial import TrialJob


def _whole(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class Protocol:
    """What to run (see the module docstring)."""

    scene: str = "single"
    objects: str = "test"
    num_objects: int = 20
    trials_per_object: int = 10
    clutter_scenes: int = 10
    object_ids: tuple[str, ...] | None = None
    workers: int = 1
    crop: str = "depth_center"
    save_failures: bool = True

    def validate(self, prefix: str = "sim") -> Protocol:
        def need(key: str, ok: bool, problem: str) -> None:
            if not ok:
                raise SimConfigError(f"{prefix}.{key}: {problem}, got {getattr(self, key)!r}")

        need(
            "scene", self.scene in SCENE_KINDS, f"unknown scene type, must be one of {SCENE_KINDS}"
        )
        need("objects", self.objects in OBJECT_SPLITS, f"must be one of {OBJECT_SPLITS}")
        need("num_objects", _whole(self.num_objects) and self.num_objects > 0, "must be >= 1")
        need(
            "trials_per_object",
            _whole(self.trials_per_object) and self.trials_per_object > 0,
            "must be an integer >= 1",
        )
        need(
            "clutter_scenes",
            _whole(self.clutter_scenes) and self.clutter_scenes > 0,
            "must be an integer >= 1",
        )
        need("workers", _whole(self.workers) and self.workers > 0, "must be an integer >= 1")
        need("crop", self.crop in CROPS, f"must be one of {CROPS}")
        return self

    def to_dict(self) -> dict:
        out = asdict(self)
        out["object_ids"] = None if self.object_ids is None else list(self.object_ids)
        return out


def split_node(node: Mapping | None, prefix: str = "sim") -> tuple[Protocol, SimConfig]:
    """The ``sim`` node -> (Protocol, SimConfig); unknown keys are errors naming them."""
    values = dict(node or {})
    names = {f.name for f in fields(Protocol)}
    protocol_values = {k: values.pop(k) for k in list(values) if k in names}
    if protocol_values.get("object_ids") is not None:
        protocol_values["object_ids"] = tuple(str(v) for v in protocol_values["object_ids"])
    try:
        config = SimConfig.from_mapping(values, prefix)
    except SimConfigError as error:
        if "unknown key" in str(error) and str(error).startswith(f"{prefix}:"):
            raise SimConfigError(f"{error}; protocol keys: {', '.join(sorted(names))}") from None
        raise
    return Protocol(**protocol_values).validate(prefix), config


def select_objects(protocol: Protocol, config: SimConfig) -> list[str]:
    """The object ids the run uses, in order (errors name the key and the available range)."""
    world = config.world
    pool = [a.id for a in catalogue(world.min_aspect, world.everyday)[protocol.objects]]
    if protocol.object_ids is not None:
        left_out = excluded(world.min_aspect)
        chosen = []
        for object_id in protocol.object_ids:
            if object_id not in pool:
                if object_id in left_out:
                    why = f"left out of the catalogue ({left_out[object_id]})"
                else:
                    why = (
                        f"not a {protocol.objects} object (the {protocol.objects} split has "
                        f"{len(pool)}: {pool[0]} ... {pool[-1]})"
                    )
                raise SimConfigError(f"sim.object_ids: {object_id!r} is {why}")
            chosen.append(object_id)
        return chosen
    if protocol.num_objects > len(pool):
        raise SimConfigError(
            f"sim.num_objects={protocol.num_objects} is out of range: the {protocol.objects} "
            f"split has {len(pool)} usable objects"
        )
    return pool[: protocol.num_objects]


def plan_jobs(protocol: Protocol, objects: list[str], seed: int, config: SimConfig) -> list:
    """The run's jobs, in the order their records are written."""
    if protocol.scene == "single":
        return [
            TrialJob(f"{object_id}/{index}", "single", (object_id,))
            for object_id in objects
            for index in range(protocol.trials_per_object)
        ]
    low, high = (int(v) for v in config.world.clutter_count)
    jobs = []
    for k in range(protocol.clutter_scenes):
        key = f"clutter/{k}"
        rng = scene_rng(seed, key, "objects")
        count = min(int(rng.integers(low, high + 1)), len(objects))
        picked = rng.choice(len(objects), size=count, replace=False)
        jobs.append(TrialJob(key, "clutter", tuple(objects[i] for i in sorted(picked))))
    return jobs
