"""Killed mid-run: the synthetic generator and the low-light builder leave no half dataset, the next
run removes their scratch folders (and says so) and produces exactly the uninterrupted result."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vergnet.data.lowlight import LowLightConfig
from vergnet.data.lowlight_copy import MANIFEST_NAME, make_lowlight_copy
from vergnet.data.synthetic import cache_name, ensure_synthetic, generate_synthetic

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
PARAMS = {"num_images": 60, "image_size": (120, 160), "seed": 6}
G15 = LowLightConfig(mode="gamma", gamma=1.5, noise_std=0.03, seed=0)


def tree(root: Path, skip: tuple[str, ...] = ()) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name not in skip
    }


def kill_when_started(cmd: list[str], scratch_glob: tuple[Path, str], sig: int) -> None:
    """Start ``cmd``; once its scratch folder holds a few files, send ``sig``; wait for the end."""
    process = subprocess.Popen(
        cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    folder, pattern = scratch_glob
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            scratch = list(folder.glob(pattern)) if folder.is_dir() else []
            if scratch and sum(1 for p in scratch[0].rglob("*") if p.is_file()) >= 5:
                break
            assert process.poll() is None, process.communicate()[1][-2000:]
            time.sleep(0.01)
        else:
            pytest.fail("the run never started writing")
        process.send_signal(sig)
        process.wait(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode != 0  # it was interrupted, not finished


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted dataset."""
    return ensure_synthetic(tmp_path_factory.mktemp("reference"), progress=False, **PARAMS)


# SIGINT runs the in-process clean-up (also tested without a subprocess): slow, the default suite
# keeps the SIGKILL case, which leaves a scratch folder behind for the next run.
KILLS = [signal.SIGKILL, pytest.param(signal.SIGINT, marks=pytest.mark.slow)]


@pytest.mark.parametrize("sig", KILLS, ids=["SIGKILL", "SIGINT"])
def test_generator_killed_mid_run(tmp_path, reference, sig, caplog):
    root = tmp_path / "synthetic"
    cmd = [
        sys.executable, "-m", "vergnet.data.synthetic", "--cache", "--out", str(root),
        "--num-images", str(PARAMS["num_images"]), "--size", "120", "160",
        "--seed", str(PARAMS["seed"]), "--workers", "1", "--no-progress",
    ]  # fmt: skip
    kill_when_started(cmd, (root, ".cornell-*.tmp-*"), sig)
    name = cache_name(**PARAMS)
    assert not (root / name).exists()  # no half dataset under the final name
    left = list(root.glob(".cornell-*.tmp-*"))
    assert len(left) == (1 if sig == signal.SIGKILL else 0)  # SIGINT cleans up on the way out
    with caplog.at_level(logging.WARNING):
        again = ensure_synthetic(root, progress=False, **PARAMS)
    assert again == root / name and tree(again) == tree(reference)
    assert sorted(p.name for p in root.iterdir()) == [name]  # no scratch folder left
    if sig == signal.SIGKILL:
        assert f"removed stale synthetic generator scratch folder {left[0]}" in caplog.text


@pytest.mark.slow
def test_generator_with_workers_killed_mid_run(tmp_path, reference):
    root = tmp_path / "synthetic"
    cmd = [
        sys.executable, "-m", "vergnet.data.synthetic", "--cache", "--out", str(root),
        "--num-images", str(PARAMS["num_images"]), "--size", "120", "160",
        "--seed", str(PARAMS["seed"]), "--workers", "2", "--no-progress",
    ]  # fmt: skip
    kill_when_started(cmd, (root, ".cornell-*.tmp-*"), signal.SIGKILL)
    time.sleep(2)  # orphaned workers notice their parent is gone and stop writing
    again = ensure_synthetic(root, progress=False, workers=2, **PARAMS)
    assert tree(again) == tree(reference)
    time.sleep(1)
    assert sorted(p.name for p in root.iterdir()) == [again.name]


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("source") / "cornell"
    return generate_synthetic(out, num_images=60, image_size=(120, 160), progress=False)


@pytest.mark.parametrize("sig", KILLS, ids=["SIGKILL", "SIGINT"])
def test_lowlight_builder_killed_mid_run(tmp_path, source, sig, caplog):
    out = tmp_path / "dark"
    cmd = [
        sys.executable, str(ROOT / "src" / "make_lowlight.py"), "data=cornell",
        f"data.root={source}", "lowlight=g1.5", f"out={out}", "progress=false",
        f"hydra.run.dir={tmp_path / 'hydra'}",
    ]  # fmt: skip
    kill_when_started(cmd, (tmp_path, ".dark.tmp-*"), sig)
    assert not out.exists()
    left = list(tmp_path.glob(".dark.tmp-*"))
    assert len(left) == (1 if sig == signal.SIGKILL else 0)
    with caplog.at_level(logging.WARNING):
        make_lowlight_copy(source, out, "cornell", G15, progress=False)
    reference = make_lowlight_copy(source, tmp_path / "reference", "cornell", G15, progress=False)
    assert tree(out, skip=(MANIFEST_NAME,)) == tree(Path(reference["out"]), skip=(MANIFEST_NAME,))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dark", "hydra", "reference"]
    if sig == signal.SIGKILL:
        assert f"removed stale low-light copy scratch folder {left[0]}" in caplog.text


def test_scratch_of_a_live_process_is_left_alone(tmp_path):
    from vergnet.data.scratch import _host, is_stale, remove_stale

    live = tmp_path / f".x.tmp-{os.getpid()}@{_host()}.abcdefgh"
    dead = tmp_path / f".y.tmp-999999999@{_host()}.abcdefgh"
    legacy = tmp_path / "out.tmp-0123abcd"
    for path in (live, dead, legacy):
        path.mkdir()
    assert not is_stale(live) and is_stale(dead)
    import re

    removed = remove_stale(tmp_path, "test", legacy=re.compile(r"^out\.tmp-[0-9a-f]{8}$"))
    assert sorted(p.name for p in removed) == sorted([dead.name, legacy.name])
    assert live.exists() and not dead.exists() and not legacy.exists()
    # an interrupted replacement: the set-aside copy comes back when the dataset is missing
    aside = tmp_path / f".data.old-999999999@{_host()}.abcdefgh"
    aside.mkdir()
    (aside / "f").write_text("kept")
    remove_stale(tmp_path, "test")
    assert (tmp_path / "data" / "f").read_text() == "kept"
