"""What a result is, as sortable keys and printed labels: dataset, evaluation setting, model
variant, low-light condition, and the captions that name them.

Every function takes an ``EvaluationResult`` (or a ``collect.Run``, which reads like one). Two
results share a table when their dataset and setting keys are equal, a row when their variant keys
are equal and a cell when their condition keys are equal too: grouping is by content, never by the
folder a run was written to.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterable

# Paper order first (Tables I/II), anything else after it alphabetically.
MODEL_ORDER = ("alexnet", "ggcnn2", "grconvnet", "grconvnet2", "vergnet")
MODEL_LABELS = {
    "alexnet": "AlexNet",
    "ggcnn2": "GG-CNN2",
    "grconvnet": "GR-ConvNet",
    "grconvnet2": "GR-ConvNetV2",
    "vergnet": "VERGNet",
}
MODALITY_ORDER = ("depth", "rgb", "rgbd")
MODALITY_LABELS = {"depth": "Depth", "rgb": "RGB", "rgbd": "RGB-D"}
FORMAT_LABELS = {"cornell": "Cornell", "jacquard": "Jacquard"}
SOURCE_WORDS = {"synthetic": "synthetic", "sim": "simulated"}


def g(x) -> str:
    """A number as short as it reads: 1.5 -> "1.5", 30.0 -> "30"."""
    return f"{float(x):g}"


# ---------------------------------------------------------------------------------------------
# Dataset


def data_source(data: dict) -> str:
    """synthetic | folder | sim | ...: ``data["source"]`` when recorded, else from older fields."""
    if data.get("source"):
        return str(data["source"])
    return "synthetic" if data.get("synthetic") is not None else "folder"


def dataset_key(r) -> tuple:
    """(format, source, input_size, crop_size): results that are on the same data."""
    d = r.data
    return (d["format"], data_source(d), d.get("input_size"), d.get("crop_size"))


def dataset_label(key: tuple) -> str:
    """ "Cornell" for the real folder, "synthetic (Cornell format)" for generated data."""
    fmt, source = key[0], key[1]
    name = FORMAT_LABELS.get(fmt, str(fmt))
    if source == "folder":
        return name
    return f"{SOURCE_WORDS.get(source, source)} ({name} format)"


def dataset_caption(key: tuple, runs: Iterable = ()) -> str:
    """ "synthetic data in Cornell format, input 112 px from 300 px crops" (+ the folder)."""
    fmt, source, size, crop = key
    name = FORMAT_LABELS.get(fmt, str(fmt))
    if source == "folder":
        text = f"{name} data"
        roots = sorted({str(r.data.get("root")) for r in runs if r.data.get("root")})
        if roots:
            text += " from " + ", ".join(f"`{root}`" for root in roots)
    else:
        text = f"{SOURCE_WORDS.get(source, source)} data in {name} format"
    if size is not None:
        text += f", input {size} px"
    if crop is not None:
        text += f" from {crop} px crops"
    return text


# ---------------------------------------------------------------------------------------------
# Evaluation setting


def setting_key(r, with_thresholds: bool = True) -> tuple:
    """The evaluation setting: crop, [thresholds,] top-k, decoding parameters, split."""
    decode = json.dumps(r.decode or {}, sort_keys=True)
    thresholds = (float(r.iou_threshold), float(r.angle_threshold)) if with_thresholds else ()
    return (r.crop_mode or None, thresholds, int(r.top_k or 1), decode, r.split or "test")


def varying_decode_keys(runs: Iterable) -> set[str]:
    """Decoding parameters that differ between the runs (named in captions)."""
    values: dict[str, set] = {}
    for r in runs:
        for k, v in (r.decode or {}).items():
            values.setdefault(k, set()).add(json.dumps(v))
    return {k for k, v in values.items() if len(v) > 1}


def _decode_caption(decode_json: str, varying: set[str]) -> str:
    decode = json.loads(decode_json)
    if not decode:
        return "decode settings not recorded"
    keys = ["min_distance", "threshold"] + sorted(
        k for k in varying if k not in ("min_distance", "threshold")
    )
    return "decode " + " ".join(f"{k}={decode[k]}" for k in keys if k in decode)


def setting_caption(setting: tuple, varying: set[str], with_crop: bool = True) -> str:
    """ "gt_center crop, IoU>0.25 & angle<30°, top-1, decode min_distance=20 threshold=0.2, ..."."""
    crop, thresholds, top_k, decode, split = setting
    parts = [f"{crop or 'unrecorded'} crop"] if with_crop else []
    if thresholds:
        parts.append(f"IoU>{g(thresholds[0])} & angle<{g(thresholds[1])}°")
    parts.append(f"top-{top_k}")
    parts.append(_decode_caption(decode, varying))
    parts.append(f"{split} split")
    return ", ".join(parts)


def setting_text(dataset: tuple, setting: tuple, varying: set[str]) -> str:
    """What tells two tables of one dataset label and crop apart (added to clashing titles)."""
    size = f"input {dataset[2]} px, " if dataset[2] is not None else ""
    return size + setting_caption(setting, varying, with_crop=False)


# ---------------------------------------------------------------------------------------------
# Model variant (a table row)


# The training recipe: loss settings and the exposure level E. A run whose recipe differs from
# the current defaults (vergnet.losses.config, their one home) is its own row, "VERGNet (loss sum)".
RECIPE_LABELS = {"loss.reduction": "loss {}", "loss.kind": "loss {}", "loss.lam": "λ={}",
                 "loss.mu": "μ={}", "enhancement.exposure_level": "E={}"}  # fmt: skip
# What results written before metrics.json recorded ``training`` were trained with, unless the
# command line (``overrides``) said otherwise: the defaults of that code.
LEGACY_RECIPE = {"loss.reduction": "mean", "loss.kind": "smooth_l1", "loss.lam": 1.0,
                 "loss.mu": 0.9, "enhancement.exposure_level": 0.6}  # fmt: skip


@functools.cache
def recipe_defaults() -> dict:
    from vergnet.losses.config import EnhancementConfig, LossConfig

    loss = LossConfig()
    return {"loss.reduction": loss.reduction, "loss.kind": loss.kind, "loss.lam": loss.lam,
            "loss.mu": loss.mu, "enhancement.exposure_level": EnhancementConfig().exposure_level}  # fmt: skip


def recipe_of(r) -> str:
    """ "" for the default training recipe, else what differs: "loss mean", "E=clean_mean".

    From metrics.json ``training`` (loss settings, exposure level); results written before it
    was recorded: ``LEGACY_RECIPE`` with the command line's overrides on top."""
    training = getattr(r, "training", None) or {}
    if training:
        values = {f"loss.{k}": v for k, v in (training.get("loss") or {}).items()}
        values["enhancement.exposure_level"] = training.get("exposure_level")
    else:
        values = dict(LEGACY_RECIPE)
        for o in getattr(r, "overrides", None) or []:
            key, _, value = str(o).lstrip("+").partition("=")
            if key in LEGACY_RECIPE:
                values[key] = value
    parts = []
    for key, default in recipe_defaults().items():
        value = values.get(key, default)
        if value is None or _same(value, default):
            continue
        parts.append(RECIPE_LABELS[key].format(value))
    return ", ".join(parts)


def _same(a, b) -> bool:
    try:
        return float(a) == float(b)
    except (TypeError, ValueError):
        return str(a) == str(b)


def variant_key(r) -> tuple:
    """A table row: (model, modality, B_FE trained); a non-default training recipe is part of
    the model element, as "vergnet|loss sum" (``split_model``)."""
    modality = r.modality or r.data.get("modality") or "?"
    recipe = recipe_of(r)
    return (f"{r.model}|{recipe}" if recipe else r.model, modality, bool(r.enhancement_trained))


def split_model(model: str) -> tuple[str, str]:
    """ "vergnet|loss sum" -> ("vergnet", "loss sum"); "vergnet" -> ("vergnet", "")."""
    base, _, recipe = model.partition("|")
    return base, recipe


def model_label(model: str) -> str:
    """ "VERGNet", or "VERGNet (loss sum)" for a non-default recipe."""
    base, recipe = split_model(model)
    label = MODEL_LABELS.get(base, base)
    return f"{label} ({recipe})" if recipe else label


def variant_sort(key: tuple) -> tuple:
    model, modality, bfe = key
    base, recipe = split_model(model)
    m = MODEL_ORDER.index(base) if base in MODEL_ORDER else len(MODEL_ORDER)
    c = MODALITY_ORDER.index(modality) if modality in MODALITY_ORDER else len(MODALITY_ORDER)
    return (m, base, recipe, c, modality, bfe)


def variant_labels(key: tuple) -> list[str]:
    """[model, modality, B_FE] as printed: ["VERGNet", "RGB-D", "✓"]."""
    model, modality, bfe = key
    return [model_label(model), MODALITY_LABELS.get(modality, modality), "✓" if bfe else "–"]


def variant_name(key: tuple) -> str:
    """One string for a legend or a comparison: "VERGNet RGB-D +B_FE"."""
    return " ".join(variant_labels(key)[:2]) + (" +B_FE" if key[2] else "")


# ---------------------------------------------------------------------------------------------
# Low-light condition (a table column)


def condition_key_of(ll: dict) -> tuple:
    """The low-light condition, sortable: (mode rank, level, the mode's other parameters).

    The seed of the noise is left out: two seeds of one condition are replicates.
    """
    mode = ll.get("mode", "gamma")
    if mode == "none":
        return (0, 1.0, ())
    if mode == "gamma":
        return (
            1,
            float(ll["gamma"]),
            (float(ll.get("noise_mean", 0)), float(ll.get("noise_std", 0))),
        )
    rest = (float(ll.get("full_well", 0)), float(ll.get("read_noise", 0)), int(ll.get("bits", 8)))
    return (2, -float(ll.get("light_level", 0)), rest)


def condition_key(r) -> tuple:
    return condition_key_of(r.lowlight)


def condition_labels(keys: list[tuple]) -> dict[tuple, str]:
    """Column labels; the noise parameters appear only where a short label would be ambiguous."""
    short = {}
    for k in keys:
        rank, level = k[0], k[1]
        short[k] = ("normal light", f"g={g(level)}", f"light={g(-level)}")[rank]
    labels = {}
    for k in keys:
        clash = sum(short[o] == short[k] for o in keys) > 1
        if clash and k[0] == 1:
            labels[k] = f"{short[k]} N({g(k[2][0])}, {g(k[2][1])})"
        elif clash and k[0] == 2:
            labels[k] = f"{short[k]} fw={g(k[2][0])} rn={g(k[2][1])} {k[2][2]}b"
        else:
            labels[k] = short[k]
    return labels


def condition_label(key: tuple) -> str:
    return condition_labels([key])[key]


def noise_caption(keys: Iterable[tuple]) -> str:
    """ "low light I^g + N(0, 0.03)" when every gamma condition shares one noise model."""
    parts = []
    noises = {k[2] for k in keys if k[0] == 1}
    if len(noises) == 1:
        mean, std = noises.pop()
        parts.append(f"low light I^g + N({g(mean)}, {g(std)})")
    elif noises:
        parts.append("low light I^g + Gaussian noise (parameters in the column labels)")
    physical = {k[2] for k in keys if k[0] == 2}
    if len(physical) == 1:
        fw, rn, bits = physical.pop()
        parts.append(
            f"physical low light (full well {g(fw)} e-, read noise {g(rn)} e-, {bits} bit)"
        )
    elif physical:
        parts.append("physical low light (parameters in the column labels)")
    return ", ".join(parts)


def images_caption(runs: Iterable) -> str:
    """ "30 images per run" (or a range): the n behind every accuracy of the table."""
    counts = sorted({int(r.num_images) for r in runs if r.num_images})
    if not counts:
        return "number of images not recorded"
    if len(counts) == 1:
        return f"n = {counts[0]} images per run"
    return f"n = {counts[0]}–{counts[-1]} images per run"


def table_caption(
    dataset: tuple, setting: tuple, runs: list, varying: set[str], note: str | None
) -> str:
    """ "Source: <data>, <note>, <setting>, <noise>, <n>." for a table of one dataset."""
    parts = [dataset_caption(dataset, runs)]
    if note:
        parts.append(note)
    parts.append(setting_caption(setting, varying))
    noise = noise_caption({condition_key(r) for r in runs})
    if noise:
        parts.append(noise)
    parts.append(images_caption(runs))
    return "Source: " + ", ".join(parts) + "."
