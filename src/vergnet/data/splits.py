"""Train / validation / test splits: image-wise, object-wise, k-fold, from id lists, or a test folder.

- ``image``: images shuffled with ``seed``; the first ``train_fraction`` train, the rest test.
- ``object``: the same over object ids, so no object is seen in both train and test (GUIDE §3).
- ``folds = k > 1``: the shuffled images (or objects) are cut into k folds; fold ``fold`` is the
  test set, the others train. ``train_fraction`` is then ignored.
- ``lists``: text files of image ids, one per line (``#`` comments and blank lines allowed):
  ``train_ids`` (required), ``test_ids`` (required unless the test set is a folder of its own) and
  ``val_ids`` (optional). An id that is not in the dataset, an id listed twice, or an id in two
  lists is an error naming the file and line. Images in no list are not used (and counted).
- a separate test folder (``test_records``, from ``data.test_root``): the test set is every image
  there; every image of the main folder is on the training side (``train_fraction`` and ``folds``
  do not apply).

Validation is carved out of the training side (``val_fraction`` of it, by the same unit: images or
objects; by images in ``lists`` mode), unless ``val_ids`` lists it, so the checkpoint is never
selected on the test set and validation never sees augmented data. ``val_fraction = 0`` leaves
validation empty (the DataModule then validates on the test split and says so).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vergnet.data.sample import DataError, SampleRecord

SPLIT_MODES = ("image", "object", "lists")


def _cut(units: list[str], fraction: float) -> tuple[list[str], list[str]]:
    n_first = int(round(len(units) * fraction))
    return units[:n_first], units[n_first:]


def _shuffled(units: set[str], seed: int) -> list[str]:
    units = sorted(units)
    order = np.random.default_rng(seed).permutation(len(units))
    return [units[i] for i in order]


def read_id_list(path: str | Path, known: set[str]) -> list[str]:
    """The image ids of a list file, in file order. Raises ``DataError`` naming the file and line
    for an id not in ``known`` or listed twice."""
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "id list not found")
    ids: list[str] = []
    first_line: dict[str, int] = {}
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        image = line.split("#", 1)[0].strip()
        if not image:
            continue
        if image in first_line:
            raise DataError(
                path, f"line {number}: {image!r} already listed on line {first_line[image]}"
            )
        if image not in known:
            raise DataError(path, f"line {number}: image id {image!r} is not in the dataset")
        first_line[image] = number
        ids.append(image)
    if not ids:
        raise DataError(path, "id list holds no image id")
    return ids


def _from_lists(
    records: list[SampleRecord], train_ids, val_ids, test_ids, has_test_folder: bool
) -> tuple[list[str], list[str] | None, list[str]]:
    known = {r.id for r in records}
    if not train_ids:
        raise ValueError("data.split.mode=lists needs data.split.train_ids (a file of image ids)")
    if has_test_folder and test_ids:
        raise ValueError(
            "data.split.test_ids and data.test_root both say what the test set is: give one"
        )
    if not has_test_folder and not test_ids:
        raise ValueError("data.split.mode=lists needs data.split.test_ids (or data.test_root)")
    lists = {"train_ids": train_ids, "val_ids": val_ids, "test_ids": test_ids}
    read = {key: read_id_list(path, known) for key, path in lists.items() if path}
    keys = list(read)
    for i, a in enumerate(keys):
        for b in keys[i + 1 :]:
            both = sorted(set(read[a]) & set(read[b]))
            if both:
                raise ValueError(
                    f"data.split.{a} ({lists[a]}) and data.split.{b} ({lists[b]}) share "
                    f"{len(both)} image id(s), e.g. {both[:3]}: the lists must not overlap"
                )
    return read["train_ids"], read.get("val_ids"), read.get("test_ids", [])


def split_records(
    records: list[SampleRecord],
    mode: str = "image",
    seed: int = 42,
    train_fraction: float = 0.9,
    val_fraction: float = 0.1,
    folds: int = 1,
    fold: int = 0,
    train_ids: str | None = None,
    val_ids: str | None = None,
    test_ids: str | None = None,
    test_records: list[SampleRecord] | None = None,
) -> dict[str, list[SampleRecord]]:
    """Split records into {"train", "val", "test"} lists (each sorted by id); deterministic.

    ``test_records`` (a separate test folder's images) become the test split as they are.
    Raises ``ValueError`` naming the ``data.split`` key for bad settings or an empty side.
    """
    if mode not in SPLIT_MODES:
        raise ValueError(f"data.split.mode must be one of {SPLIT_MODES}, got {mode!r}")
    if not 0.0 < train_fraction < 1.0:
        raise ValueError(f"data.split.train_fraction must be in (0, 1), got {train_fraction}")
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"data.split.val_fraction must be in [0, 1), got {val_fraction}")
    if isinstance(folds, bool) or int(folds) != folds or folds < 1 or not 0 <= fold < folds:
        raise ValueError(f"data.split.fold must be in [0, folds={folds}), got {fold}")
    if mode != "lists" and (train_ids or val_ids or test_ids):
        raise ValueError(
            f"data.split.train_ids / val_ids / test_ids need data.split.mode=lists (it is {mode!r})"
        )
    has_test_folder = test_records is not None
    if has_test_folder and folds > 1:
        raise ValueError("data.split.folds > 1 and data.test_root exclude each other")

    unit_of = (lambda r: r.object_id) if mode == "object" else (lambda r: r.id)
    if mode == "lists":
        fit_units, val_units, test_units = _from_lists(
            records, train_ids, val_ids, test_ids, has_test_folder
        )
        if val_units is None:  # carve validation out of the training list, by image
            fit_units, val_units = _cut(_shuffled(set(fit_units), seed), 1.0 - val_fraction)
    else:
        units = _shuffled({unit_of(r) for r in records}, seed)
        if has_test_folder:
            train_units, test_units = units, []
        elif folds > 1:
            parts = np.array_split(np.arange(len(units)), folds)
            test_units = [units[i] for i in parts[fold]]
            train_units = [u for u in units if u not in set(test_units)]
        else:
            train_units, test_units = _cut(units, train_fraction)
        fit_units, val_units = _cut(train_units, 1.0 - val_fraction)

    side = {u: "train" for u in fit_units}
    side.update({u: "val" for u in val_units})
    side.update({u: "test" for u in test_units})
    out: dict[str, list[SampleRecord]] = {"train": [], "val": [], "test": []}
    for r in sorted(records, key=lambda r: r.id):
        name = side.get(unit_of(r))
        if name is not None:  # lists mode: images in no list are not used
            out[name].append(r)
    if has_test_folder:
        out["test"] = sorted(test_records, key=lambda r: r.id)
    check_sides(
        out,
        val_allowed_empty=val_fraction == 0.0 and not val_ids,
        context=(
            f"{len(records)} images, mode={mode}, train_fraction={train_fraction}, "
            f"val_fraction={val_fraction}, folds={folds}"
        ),
    )
    return out


def check_sides(splits: dict[str, list], val_allowed_empty: bool, context: str) -> None:
    """Raise ``ValueError`` when a split side is empty (validation may be, when so configured)."""
    for name in ("train", "val", "test"):
        if not splits[name] and not (name == "val" and val_allowed_empty):
            raise ValueError(
                f"data.split leaves the {name} side empty ({context}): use more data or other "
                "fractions"
            )
