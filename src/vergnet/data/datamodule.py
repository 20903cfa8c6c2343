"""The LightningDataModule: find the data, check it, split it, serve batches; say what it did.

Where the data comes from (``sources``): ``format`` picks the reader (``vergnet.data.formats``);
with ``synthetic`` set, a generator (``synthetic.generator``, default the tabletop one) writes a
dataset of that format under ``root`` first (cached, keyed by its parameters) and the same reader
serves it; with ``synthetic: null`` ``root`` is a dataset folder of one's own, which must exist.
``test_root`` (and ``synthetic.test_images``) give a test set of its own; ``split="all"`` serves
every image un-augmented. Set-up logs one line that says which source it is, checks every image
(``checks``), reads the low-light manifest of an offline copy (never darkening one twice by
mistake), and records it all in ``describe()``, which goes into metrics.json.

Every configuration error stops here, before training, with a message that names the key.
"""

from __future__ import annotations

import inspect
import logging
import math
from pathlib import Path

import lightning as L
from lightning.pytorch.utilities import rank_zero_info
from torch.utils.data import DataLoader

from vergnet.config import MODALITY_CHANNELS
from vergnet.data.checks import DatasetSummary, verify_records
from vergnet.data.dataset import (
    AugmentConfig,
    GraspDataset,
    SampleCache,
    ViewConfig,
    collate_grasp_batch,
)
from vergnet.data.formats import format_names, get_format, reader_for  # noqa: F401 (re-export)
from vergnet.data.lowlight import LowLightConfig
from vergnet.data.lowlight_copy import effective_lowlight
from vergnet.data.preprocess import CROP_MODES
from vergnet.data.sample import Sample, SampleRecord
from vergnet.data.samplers import EvalSampler, TrainSampler
from vergnet.data.sources import DataSource, resolve_source
from vergnet.data.splits import check_sides, split_records
from vergnet.decode_config import OPENING_SCALE

log = logging.getLogger(__name__)

SPLITS = ("train", "val", "test", "all")
AUTO_LIMIT = 2000  # verify / cache "auto": full check and in-memory cache up to this many images
FEW_VAL_IMAGES = 2  # a validation set this small selects checkpoints on noise: warn


class RecordLoader:
    """``load(record)`` by the record's format, with the data config's reader options."""

    def __init__(self, default_format: str, options: dict):
        self.default_format = default_format
        self.options = options
        self._loads: dict = {}

    def __call__(self, record: SampleRecord) -> Sample:
        fmt = record.format or self.default_format
        if fmt not in self._loads:
            self._loads[fmt] = get_format(fmt).reader(self.options)[1]
        return self._loads[fmt](record)


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_number(key: str, value, ok: bool, problem: str) -> None:
    if not ok:
        raise ValueError(f"{key} must be {problem}, got {value!r}")


def _positive(value) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value > 0
    )


class GraspDataModule(L.LightningDataModule):
    """Cornell / Jacquard / generated grasp data for train, val, test, all and predict.

    Args mirror ``conf/data/*.yaml``; see the README's data section for every key.
    """

    def __init__(
        self,
        format: str = "cornell",
        root: str | None = None,
        synthetic: dict | None = None,
        modality: str = "rgbd",
        input_size: int = 224,
        crop_size: int | None = 224,
        lowlight: dict | None = None,
        split: dict | None = None,
        augment: dict | None = None,
        train_crop: str = "gt_center",
        eval_crop: str = "gt_center",
        opening_scale: float = OPENING_SCALE,
        batch_size: int = 8,
        eval_batch_size: int | None = None,
        num_workers: int = 0,
        skip_bad: bool = False,
        verify: str = "auto",
        cache: str | bool = "auto",
        id_map: str | None = None,
        depth_source: str = "perfect",
        limit: int | None = None,
        test_root: str | None = None,
        test_format: str | None = None,
        seed: int = 0,
        darken_dark_copy: bool = False,
    ):
        super().__init__()
        get_format(format)
        if test_format is not None:
            get_format(test_format, key="data.test_format")
        if modality not in MODALITY_CHANNELS:
            raise ValueError(
                f"data.modality must be one of {sorted(MODALITY_CHANNELS)}, got {modality!r}"
            )
        if not root:
            raise ValueError("data.root is missing: set it to the dataset directory")
        for key, mode in (("data.train_crop", train_crop), ("data.eval_crop", eval_crop)):
            if mode not in CROP_MODES:
                raise ValueError(f"{key} must be one of {CROP_MODES}, got {mode!r}")
        if cache not in ("auto", True, False):
            raise ValueError(f"data.cache must be auto, true or false, got {cache!r}")
        if verify not in ("auto", "full", "quick"):
            raise ValueError(f"data.verify must be auto, full or quick, got {verify!r}")
        if depth_source not in ("perfect", "stereo"):
            raise ValueError(f"data.depth_source must be perfect or stereo, got {depth_source!r}")
        _check_number(
            "data.input_size",
            input_size,
            _is_int(input_size) and input_size >= 16 and input_size % 4 == 0,
            "a multiple of 4 and >= 16",
        )
        _check_number(
            "data.crop_size",
            crop_size,
            crop_size is None or _positive(crop_size),
            "a positive number of frame pixels, or null for the whole shorter side",
        )
        _check_number("data.opening_scale", opening_scale, _positive(opening_scale), "> 0 (px)")
        _check_number(
            "data.batch_size", batch_size, _is_int(batch_size) and batch_size >= 1, ">= 1"
        )
        _check_number(
            "data.eval_batch_size",
            eval_batch_size,
            eval_batch_size is None or (_is_int(eval_batch_size) and eval_batch_size >= 1),
            ">= 1 or null",
        )
        _check_number(
            "data.num_workers", num_workers, _is_int(num_workers) and num_workers >= 0, ">= 0"
        )
        _check_number(
            "data.limit", limit, limit is None or (_is_int(limit) and limit >= 1), ">= 1 or null"
        )
        _check_number("data.seed", seed, _is_int(seed), "an integer")
        self.lowlight = LowLightConfig.from_mapping(lowlight or {"mode": "none"})
        self.split_cfg = dict(split or {})
        known = set(inspect.signature(split_records).parameters) - {"records", "test_records"}
        for key in self.split_cfg:
            if key not in known:
                raise ValueError(f"data.split.{key}: unknown key (known: {sorted(known)})")
        self.augment = self._augment(augment)
        self.save_hyperparameters(logger=False)
        self.summary = DatasetSummary()
        self.test_split = "test"  # what test_dataloader serves (eval.py split=val|train|all)
        self.source: DataSource | None = None
        self.effective_lowlight: dict = {}
        self.splits: dict[str, list[SampleRecord]] = {}
        self._datasets: dict[tuple[str, bool], GraspDataset] = {}
        self._seen_failures: set[str] = set()

    @staticmethod
    def _augment(augment: dict | None) -> AugmentConfig:
        aug = dict(augment or {})
        known = set(AugmentConfig.__dataclass_fields__)
        for key in aug:
            if key not in known:
                raise ValueError(f"data.augment.{key}: unknown key (known: {sorted(known)})")
        if "zoom" in aug:
            aug["zoom"] = tuple(aug["zoom"])
            if len(aug["zoom"]) != 2 or not all(_positive(z) for z in aug["zoom"]):
                raise ValueError(f"data.augment.zoom must be [low, high] > 0, got {aug['zoom']}")
            lo, hi = aug["zoom"]
            if not 0 < lo <= hi:
                raise ValueError(f"data.augment.zoom must be 0 < low <= high, got {aug['zoom']}")
        jitter = aug.get("center_jitter", 0.0)
        _check_number(
            "data.augment.center_jitter",
            jitter,
            jitter == 0 or _positive(jitter),
            ">= 0 (frame px)",
        )
        return AugmentConfig(**aug)

    # --- where the data is -------------------------------------------------------------------

    @property
    def in_channels(self) -> int:
        return MODALITY_CHANNELS[self.hparams.modality]

    def resolve_source(self) -> DataSource:
        """The data source (generated data is made on first use), checked; cached."""
        if self.source is None:
            h = self.hparams
            self.source = resolve_source(h.format, h.root, h.synthetic, h.test_root, h.test_format)
        return self.source

    def dataset_root(self) -> Path:
        """The directory the reader reads; for synthetic data, the generated (cached) copy."""
        return self.resolve_source().root

    def prepare_data(self) -> None:
        # Generation happens once, on rank 0 (Lightning calls prepare_data there only).
        self.resolve_source()

    # --- set-up: discover, split, verify -------------------------------------------------------

    def _discover(self, root: Path, fmt: str, key: str) -> list[SampleRecord]:
        """Every image of format ``fmt`` under ``root``; what the reader skipped goes to the
        summary; files of another format in the same folder are counted and warned about."""
        h = self.hparams
        discover, _ = get_format(fmt).reader({"id_map": h.id_map, "depth_source": h.depth_source})
        records, problems = discover(root)
        for problem in problems:
            self.summary.add(problem)
        others = {
            name: len(get_format(name).find_rgb(root)) for name in format_names() if name != fmt
        }
        others = {name: n for name, n in others.items() if n}
        if not records:
            hint = "".join(
                f"; it holds {n} {name} images: set data.format={name} (data={name})"
                for name, n in others.items()
            )
            raise ValueError(f"{key}={root}: no {fmt} images found{hint}")
        for name, n in others.items():
            self.summary.other_formats[name] = self.summary.other_formats.get(name, 0) + n
            log.warning(
                f"{key}={root}: {n} {name} images beside the {len(records)} {fmt} images are "
                f"ignored (data.format={fmt})"
            )
        return records[: h.limit] if h.limit else records

    def setup(self, stage: str | None = None) -> None:
        if self.splits:
            return
        h = self.hparams
        source = self.resolve_source()
        rank_zero_info(source.line())
        self.effective_lowlight = self._effective_lowlight(source)
        self.summary.root = str(source.root)
        self.summary.test_root = str(source.test_root) if source.test_root else None
        records = self._discover(source.root, source.format, "data.root")
        test_records = None
        if source.test_root is not None:
            test_records = self._discover(source.test_root, source.test_format, "data.test_root")
        splits = split_records(records, **self.split_cfg, test_records=test_records)
        used = {id(r) for part in splits.values() for r in part}
        for record in records:
            if id(record) not in used:  # lists mode: an image in no list
                self.summary.notes.setdefault("in no split list, not used", []).append(record.id)

        total = sum(len(v) for v in splits.values())
        load = RecordLoader(h.format, {"id_map": h.id_map, "depth_source": h.depth_source})
        caching = h.cache is True or (h.cache == "auto" and total <= AUTO_LIMIT)
        cache = SampleCache(load) if caching else None
        full = caching or h.verify == "full" or (h.verify == "auto" and total <= AUTO_LIMIT)
        # Scored images are always checked: the denominators of every metric are known up front.
        names = ("train", "val", "test") if full else ("val", "test")
        checked = [r for name in names for r in splits[name]]
        self.summary.verified = "full" if full else "quick (training images at load time)"
        kept = verify_records(
            checked,
            load,
            self.summary,
            h.skip_bad,
            keep=cache.put if cache is not None else None,
            desc="loading dataset" if cache is not None else "checking dataset",
        )
        bad = {id(r) for r in checked} - {id(r) for r in kept}
        no_val = not splits["val"]  # configured so (val_fraction = 0): not emptied by bad images
        splits = {name: [r for r in part if id(r) not in bad] for name, part in splits.items()}
        context = f"{total} images, {self.summary.skipped_images} skipped as bad"
        check_sides(splits, val_allowed_empty=no_val, context=context)
        splits["all"] = sorted(
            (r for name in ("train", "val", "test") for r in splits[name]),
            key=lambda r: (r.id, str(r.rgb_path)),
        )
        self.summary.images = len(splits["all"])
        self.summary.split = {k: len(v) for k, v in splits.items() if k != "all"}
        self.splits = splits
        self._load = cache if cache is not None else load
        rank_zero_info(str(self.summary))
        rank_zero_info(f"lowlight: {self.effective_lowlight['applied']}")
        self._warn_about_validation()

    def _effective_lowlight(self, source: DataSource) -> dict:
        h = self.hparams
        evaluated = source.test_root or source.root
        condition = effective_lowlight(evaluated, self.lowlight, h.darken_dark_copy)
        if source.test_root is not None:
            train = effective_lowlight(source.root, self.lowlight, h.darken_dark_copy)
            if train["applied"] != condition["applied"]:
                condition = {**condition, "train_data": train}
        return condition

    def _warn_about_validation(self) -> None:
        if self.val_is_test:
            log.warning(
                f"no validation split (data.split.val_fraction=0): validating on the test split "
                f"({len(self.splits['test'])} images), so the checkpoint is selected on test "
                "(datamodule.val_is_test)"
            )
        if self.num_val_images <= FEW_VAL_IMAGES:
            log.warning(
                f"validation has only {self.num_val_images} image(s): checkpoint selection on it "
                "is noise; use more data or a larger data.split.val_fraction"
            )

    @property
    def val_is_test(self) -> bool:
        """True when there is no validation split and validation runs on the test split."""
        if not self.splits:
            self.setup()
        return not self.splits["val"]

    @property
    def num_val_images(self) -> int:
        """Images validation runs on (the test split's when ``val_is_test``)."""
        if not self.splits:
            self.setup()
        return len(self.splits["test"] if self.val_is_test else self.splits["val"])

    def view(self, train: bool) -> ViewConfig:
        h = self.hparams
        return ViewConfig(
            modality=h.modality,
            input_size=h.input_size,
            crop_size=h.crop_size,
            crop_mode=h.train_crop if train else h.eval_crop,
            opening_scale=h.opening_scale,
            augment=self.augment if train else None,
            lowlight=self.lowlight,
        )

    def dataset(self, split: str, fixed: bool | None = None) -> GraspDataset:
        """A split's dataset: "train" (augmented), "val", "test" or "all" (never augmented).

        ``fixed=True`` serves any split in the fixed (evaluation) view: un-augmented, darkened
        with per-image seeds, e.g. to score the training images as the test images are scored.
        """
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        if not self.splits:
            self.setup()
        train = split == "train" and not fixed
        key = (split, train)
        if key not in self._datasets:
            records = self.splits[split]
            if split == "val" and not records:  # val_fraction = 0: validate on the test split
                records = self.splits["test"]
            self._datasets[key] = GraspDataset(
                records,
                self._load,
                self.view(train=train),
                train=train,
                seed=self.hparams.seed,
                skip_bad=self.hparams.skip_bad,
                keep_darkened=isinstance(self._load, SampleCache),
            )
        return self._datasets[key]

    # --- loaders -----------------------------------------------------------------------------

    def _rank(self) -> tuple[int, int]:
        """(rank, world size) of the attached trainer; (0, 1) without one."""
        trainer = getattr(self, "trainer", None)
        if trainer is None:
            return 0, 1
        return int(trainer.global_rank), int(trainer.world_size)

    def _make_loader(self, dataset: GraspDataset, sampler, batch_size: int) -> DataLoader:
        h = self.hparams
        return DataLoader(
            dataset,
            batch_size=batch_size,
            sampler=sampler,
            num_workers=h.num_workers,
            collate_fn=collate_grasp_batch,
            persistent_workers=h.num_workers > 0,
            drop_last=False,
        )

    def train_dataloader(self) -> DataLoader:
        """Shuffled per epoch by (seed, epoch), this rank's equal-length shard."""
        dataset = self.dataset("train")
        rank, world = self._rank()
        sampler = TrainSampler(len(dataset), self.hparams.seed, num_replicas=world, rank=rank)
        return self._make_loader(dataset, sampler, self.hparams.batch_size)

    def eval_dataloader(self, split: str) -> DataLoader:
        """Any split in the fixed view (``dataset(split, fixed=True)``: the training images too),
        in order, this rank's unpadded shard: every image once over all ranks."""
        dataset = self.dataset(split, fixed=True)
        rank, world = self._rank()
        h = self.hparams
        sampler = EvalSampler(len(dataset), num_replicas=world, rank=rank)
        return self._make_loader(dataset, sampler, h.eval_batch_size or h.batch_size)

    def val_dataloader(self) -> DataLoader:
        return self.eval_dataloader("val")

    def test_dataloader(self) -> DataLoader:
        """The split ``trainer.test`` scores: ``test_split`` ("test" unless evaluation sets it)."""
        return self.eval_dataloader(self.test_split)

    def predict_dataloader(self) -> DataLoader:
        return self.eval_dataloader("test")

    def on_before_batch_transfer(self, batch, dataloader_idx: int):
        """Record training images that failed to load (and were replaced) in the summary."""
        failures = batch.pop("load_failures", None) if isinstance(batch, dict) else None
        for failure in failures or ():
            image = failure.split(": ", 1)[0]
            if image not in self._seen_failures:
                self._seen_failures.add(image)
                self.summary.load_failures.append(failure)
                log.warning(
                    f"training image failed to load and was replaced by the next one "
                    f"({len(self._seen_failures)} so far, see describe()['summary']): {failure}"
                )
        return batch

    # --- what the data is ----------------------------------------------------------------------

    def crop_rule(self) -> dict:
        """The crop and resize: crop window, network input, resize factor, crop modes."""
        h = self.hparams
        sizes = self.summary.frame_sizes
        if h.crop_size:
            window, factor = f"{h.crop_size} frame px", h.input_size / h.crop_size
        else:
            window = "whole shorter side"
            shorter = {min(int(v) for v in s.split("x")) for s in sizes}
            factor = h.input_size / shorter.pop() if len(shorter) == 1 else None
        return {
            "crop_size": h.crop_size,
            "crop_window": window,
            "input_size": h.input_size,
            "resize_factor": factor,
            "train_crop": h.train_crop,
            "eval_crop": h.eval_crop,
            "frame_sizes": dict(sizes),
        }

    def describe(self) -> dict:
        """Everything that defines the data, for metrics.json and the loggers."""
        h = self.hparams
        if self.source is not None:
            source = self.source.as_dict()
        else:
            kind = "synthetic" if h.synthetic is not None else "folder"
            source = {"source": kind, "root": h.root, "test_root": h.test_root}
        if self.source is not None and self.source.generator:
            source["generator"] = self.source.generator
        return {
            "format": h.format,
            **source,
            "synthetic": dict(h.synthetic) if h.synthetic is not None else None,
            "modality": h.modality,
            "input_size": h.input_size,
            "crop_size": h.crop_size,
            "train_crop": h.train_crop,
            "eval_crop": h.eval_crop,
            "crop": self.crop_rule(),
            "lowlight": self.effective_lowlight or {**self.lowlight.to_dict(), "applied": "?"},
            "lowlight_online": self.lowlight.to_dict(),
            "split": self.split_cfg,
            "val_is_test": self.val_is_test if self.splits else None,
            "num_val_images": self.num_val_images if self.splits else None,
            "seed": h.seed,
            "summary": self.summary.as_dict(),
        }
