"""Offline low-light copies: make_lowlight_copy and the Hydra CLI src/make_lowlight.py."""

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile

import cli
from vergnet.data import lowlight_copy
from vergnet.data.lowlight import LowLightConfig, apply_lowlight, darken, sample_seed
from vergnet.data.lowlight_copy import MANIFEST_NAME, make_lowlight_copy

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
CFG = LowLightConfig(mode="gamma", gamma=1.8, noise_mean=0.0, noise_std=0.05, seed=11)


def write_cornell_tree(root: Path) -> Path:
    """A tiny Cornell-format tree: 2 images in 01/, one with an empty cneg, an id map at the top."""
    rng = np.random.default_rng(0)
    folder = root / "01"
    folder.mkdir(parents=True)
    for n in ("0100", "0101"):
        bgr = rng.integers(0, 256, size=(24, 32, 3), dtype=np.uint8)
        assert cv2.imwrite(str(folder / f"pcd{n}r.png"), bgr)
        tifffile.imwrite(
            folder / f"pcd{n}d.tiff", rng.uniform(0.5, 0.7, (24, 32)).astype(np.float32)
        )
        (folder / f"pcd{n}cpos.txt").write_bytes(b"10 12 \r\n20 12 \r\n20 16 \r\n10 16 \r\n")
        (folder / f"pcd{n}.txt").write_text("# .PCD v.7\nDATA ascii\n0.1 0.2 0.3 0 0\n")
    (folder / "pcd0100cneg.txt").write_bytes(b"")
    (folder / "pcd0101cneg.txt").write_bytes(b"1 2\r\n3 4\r\n5 6\r\n7 8\r\n")
    (root / "object_ids.csv").write_text("image_id,object_id\npcd0100,0\npcd0101,0\n")
    return root


def files_under(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def expected_dark(src_png: Path, cfg: LowLightConfig, image_id: str) -> np.ndarray:
    """The reference: darken() on the float RGB with the per-image seed, rounded to 8 bits (BGR)."""
    rgb = cv2.imread(str(src_png), cv2.IMREAD_UNCHANGED)[:, :, ::-1].astype(np.float32) / 255
    seed = sample_seed(cfg.seed, image_id)
    dark = darken(rgb, cfg.gamma, cfg.noise_mean, cfg.noise_std, seed=seed)
    return np.round(dark * 255).astype(np.uint8)[:, :, ::-1]


def test_copy_darkens_rgb_and_copies_everything_else(tmp_path):
    src = write_cornell_tree(tmp_path / "src")
    out = tmp_path / "out"
    manifest = make_lowlight_copy(src, out, "cornell", CFG, progress=False)

    assert files_under(out) == sorted(files_under(src) + [MANIFEST_NAME])
    for rel in files_under(src):
        a, b = src / rel, out / rel
        assert os.stat(a).st_ino != os.stat(b).st_ino and os.stat(b).st_nlink == 1  # a real copy
        if rel.endswith("r.png"):
            got = cv2.imread(str(b), cv2.IMREAD_UNCHANGED)
            want = expected_dark(a, CFG, Path(rel).name[: -len("r.png")])
            np.testing.assert_array_equal(got, want)
            assert got.mean() < cv2.imread(str(a)).mean()  # it is darker
        else:
            assert a.read_bytes() == b.read_bytes(), rel

    on_disk = json.loads((out / MANIFEST_NAME).read_text())
    assert on_disk == manifest
    assert on_disk["lowlight"] == CFG.to_dict()
    assert on_disk["source_root"] == str(src.resolve())
    assert on_disk["format"] == "cornell"
    assert on_disk["counts"] == {"rgb_darkened": 2, "copied": 9, "files": 11}
    assert "sha256" in on_disk["seed_rule"] and on_disk["versions"]["vergnet"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "src"]  # no scratch left


def test_the_two_images_get_different_noise(tmp_path):
    # Same pixels in both images: only the per-image seed differs.
    src = tmp_path / "src" / "01"
    src.mkdir(parents=True)
    grey = np.full((16, 16, 3), 128, dtype=np.uint8)
    for n in ("0100", "0101"):
        cv2.imwrite(str(src / f"pcd{n}r.png"), grey)
    make_lowlight_copy(src.parent, tmp_path / "out", "cornell", CFG, progress=False)
    a = cv2.imread(str(tmp_path / "out/01/pcd0100r.png"))
    b = cv2.imread(str(tmp_path / "out/01/pcd0101r.png"))
    assert not np.array_equal(a, b)


def test_jacquard_only_rgb_is_darkened_not_the_mask(tmp_path):
    obj = tmp_path / "src" / "abc123"
    obj.mkdir(parents=True)
    rng = np.random.default_rng(1)
    cv2.imwrite(str(obj / "0_abc123_RGB.png"), rng.integers(0, 256, (20, 20, 3), dtype=np.uint8))
    mask = np.zeros((20, 20), np.uint8)
    mask[5:15, 5:15] = 255
    cv2.imwrite(str(obj / "0_abc123_mask.png"), mask)
    tifffile.imwrite(obj / "0_abc123_perfect_depth.tiff", np.ones((20, 20), np.float32))
    (obj / "0_abc123_grasps.txt").write_text("10;10;30.0;8;4\n")
    cfg = LowLightConfig(mode="physical", light_level=0.2, seed=3)
    out = tmp_path / "out"
    manifest = make_lowlight_copy(tmp_path / "src", out, "jacquard", cfg, progress=False)
    assert manifest["counts"]["rgb_darkened"] == 1 and manifest["counts"]["copied"] == 3
    assert (out / "abc123/0_abc123_mask.png").read_bytes() == (
        obj / "0_abc123_mask.png"
    ).read_bytes()
    rgb = cv2.imread(str(obj / "0_abc123_RGB.png"))[:, :, ::-1].astype(np.float32) / 255
    want = np.round(apply_lowlight(cfg, rgb, seed=cfg.seed_for("0_abc123")) * 255).astype(np.uint8)
    got = cv2.imread(str(out / "abc123/0_abc123_RGB.png"))[:, :, ::-1]
    np.testing.assert_array_equal(got, want)


def test_existing_out_is_refused_unless_overwrite(tmp_path):
    src = write_cornell_tree(tmp_path / "src")
    out = tmp_path / "out"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    with pytest.raises(FileExistsError, match="overwrite"):
        make_lowlight_copy(src, out, "cornell", CFG, progress=False)
    assert (out / "stale.txt").exists()
    make_lowlight_copy(src, out, "cornell", CFG, overwrite=True, progress=False)
    assert not (out / "stale.txt").exists() and (out / MANIFEST_NAME).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "src"]  # no tmp / old left


@pytest.mark.parametrize("error", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_interruption_leaves_no_out(tmp_path, monkeypatch, error):
    src = write_cornell_tree(tmp_path / "src")
    real = lowlight_copy._darken_png
    calls = []

    def fail_on_second(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise error
        return real(*args, **kwargs)

    monkeypatch.setattr(lowlight_copy, "_darken_png", fail_on_second)
    with pytest.raises(type(error)):
        make_lowlight_copy(src, tmp_path / "out", "cornell", CFG, progress=False)
    assert len(calls) == 2  # it did fail half-way, after writing one image
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src"]


def test_interrupted_overwrite_keeps_the_old_copy(tmp_path, monkeypatch):
    src = write_cornell_tree(tmp_path / "src")
    out = tmp_path / "out"
    make_lowlight_copy(src, out, "cornell", CFG, progress=False)
    before = (out / MANIFEST_NAME).read_bytes()

    def boom(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(lowlight_copy, "_darken_png", boom)
    with pytest.raises(RuntimeError, match="boom"):
        make_lowlight_copy(src, out, "cornell", CFG, overwrite=True, progress=False)
    assert (out / MANIFEST_NAME).read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "src"]


def test_bad_arguments_raise_clear_errors(tmp_path):
    src = write_cornell_tree(tmp_path / "src")
    with pytest.raises(FileNotFoundError, match="data.root"):
        make_lowlight_copy(tmp_path / "missing", tmp_path / "out", "cornell", CFG)
    with pytest.raises(ValueError, match="data.format"):
        make_lowlight_copy(src, tmp_path / "out", "graspnet", CFG)
    with pytest.raises(ValueError, match="no jacquard RGB images"):
        make_lowlight_copy(src, tmp_path / "out", "jacquard", CFG)
    with pytest.raises(ValueError, match="lowlight.mode"):
        make_lowlight_copy(src, tmp_path / "out", "cornell", LowLightConfig(mode="none"))
    with pytest.raises(ValueError, match="lowlight.gamma"):
        make_lowlight_copy(src, tmp_path / "out", "cornell", {"mode": "gamma", "gamma": -1})
    with pytest.raises(ValueError, match="contain"):
        make_lowlight_copy(src, src / "dark", "cornell", CFG)
    make_lowlight_copy(src, tmp_path / "out", "cornell", CFG, progress=False)
    with pytest.raises(ValueError, match="already a low-light copy"):
        make_lowlight_copy(tmp_path / "out", tmp_path / "out2", "cornell", CFG)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "src"]


def test_real_cornell_sample(tmp_path):
    src = SHARED / "cornell"
    if not (src / "01").is_dir():
        pytest.skip(
            f"real Cornell samples not found at {src} (../shared is absent on a fresh clone)"
        )
    out = tmp_path / "out"
    manifest = make_lowlight_copy(src, out, "cornell", CFG, progress=False)
    n_rgb = len(list(src.rglob("*r.png")))
    assert n_rgb > 0 and manifest["counts"]["rgb_darkened"] == n_rgb
    assert files_under(out) == sorted(files_under(src) + [MANIFEST_NAME])
    first = sorted(src.rglob("*r.png"))[0]
    got = cv2.imread(str(out / first.relative_to(src)))
    np.testing.assert_array_equal(got, expected_dark(first, CFG, first.name[: -len("r.png")]))


# -----------------------------------------------------------------------------
# The Hydra CLI


CONF_GROUPS = ("conf/data/cornell.yaml", "conf/lowlight/g1.5.yaml", "conf/paths/default.yaml")


def test_hydra_cli(tmp_path):
    missing = [p for p in CONF_GROUPS if not (ROOT / p).is_file()]
    if missing:
        pytest.skip(f"the project's config groups are not written yet: {missing}")
    src = write_cornell_tree(tmp_path / "src")
    out = tmp_path / "out"
    args = [
        "data=cornell",
        f"data.root={src}",
        "lowlight=g1.5",
        "lowlight.gamma=1.8",
        "lowlight.noise_std=0.05",
        "lowlight.seed=11",
        f"out={out}",
        "progress=false",
    ]
    cli.run("make_lowlight.py", *args, f"hydra.run.dir={tmp_path / 'hydra'}")
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["format"] == "cornell" and manifest["source_root"] == str(src.resolve())
    light = manifest["lowlight"]
    assert (light["mode"], light["gamma"], light["noise_std"], light["seed"]) == (
        "gamma",
        1.8,
        0.05,
        11,
    )
    cfg = LowLightConfig.from_mapping(light)
    png = src / "01" / "pcd0101r.png"
    got = cv2.imread(str(out / "01" / "pcd0101r.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(got, expected_dark(png, cfg, "pcd0101"))
    assert files_under(out) == sorted(files_under(src) + [MANIFEST_NAME])

    # a second run onto the same out fails with a clear message and leaves the copy alone
    again = cli.run("make_lowlight.py", *args, f"hydra.run.dir={tmp_path / 'hydra2'}", ok=False)
    assert again.returncode != 0 and "overwrite" in again.stderr and str(out) in again.stderr
    assert json.loads((out / MANIFEST_NAME).read_text()) == manifest
