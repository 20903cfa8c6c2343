"""metrics.json / per_image.csv: one schema, written atomically, read back with clear errors."""

import json

import pytest

from vergnet.io import atomic_write_text, publish_dir
from vergnet.results import (
    EvaluationResult,
    ResultError,
    paired_outcomes,
    read_per_image,
    read_result,
    write_per_image,
)


def _result(**kw) -> EvaluationResult:
    base = dict(model="vergnet", split="test", iou_threshold=0.25, angle_threshold=30.0, top_k=1)
    return EvaluationResult.from_counts(15, 30, **{**base, **kw})


def test_round_trip_with_interval(tmp_path):
    r = _result(checkpoint_selection="val", inference_ms_per_image=12.5)
    path = r.write(tmp_path)
    back = read_result(tmp_path)
    assert back == r and path.name == "metrics.json"
    assert back.grasp_accuracy == 0.5 and back.accuracy_ci95[0] == pytest.approx(0.3315, abs=1e-4)
    _result().write(tmp_path)  # no timing: NaN, which JSON cannot hold, is written as null
    assert json.loads(path.read_text())["inference_ms_per_image"] is None
    assert (
        read_result(tmp_path).inference_ms_per_image != read_result(tmp_path).inference_ms_per_image
    )


def test_first_wave_metrics_json_still_reads(tmp_path):
    (tmp_path / "metrics.json").write_text(
        json.dumps(
            {
                "model": "grconvnet",
                "grasp_accuracy": 0.5,
                "iou_threshold": 0.25,
                "angle_threshold": 30.0,
                "num_images": 30,
                "lowlight": {},
                "data": {},
                "foo": 1,
            }
        )
    )
    r = read_result(tmp_path / "metrics.json")
    assert r.num_successes == 15 and r.checkpoint_selection == "unknown" and r.extra == {"foo": 1}


@pytest.mark.parametrize(
    "content, message",
    [("{", "not valid JSON"), ("[]", "JSON object"), ('{"model": "x"}', "missing")],
)
def test_bad_metrics_files_name_the_file(tmp_path, content, message):
    path = tmp_path / "metrics.json"
    path.write_text(content)
    with pytest.raises(ResultError, match=message) as err:
        read_result(path)
    assert str(path) in str(err.value)


def test_inconsistent_counts_and_selection_are_refused():
    with pytest.raises(ValueError, match="num_successes"):
        EvaluationResult("m", "test", 3, 4, 1.0, 0.25, 30.0, 1)
    with pytest.raises(ValueError, match="checkpoint_selection"):
        _result(checkpoint_selection="best")


def test_per_image_round_trip_and_pairing(tmp_path):
    rows = [
        {
            "id": f"img{i}",
            "success": i % 2,
            "best_iou": 0.3,
            "angle_error_deg": 5.0,
            "score": 0.9,
            "x": 1,
            "y": 2,
            "angle": 0.0,
            "opening": 30,
            "jaw": 15,
            "num_targets": 3,
        }
        for i in range(4)
    ]
    write_per_image(tmp_path, rows)
    outcomes = read_per_image(tmp_path)
    assert outcomes == {"img0": False, "img1": True, "img2": False, "img3": True}
    ids, a, b = paired_outcomes(outcomes, {k: True for k in outcomes})
    assert ids == sorted(outcomes) and b == [True] * 4
    with pytest.raises(ValueError, match="same test images"):
        paired_outcomes(outcomes, {"img0": True})


def test_per_image_errors(tmp_path):
    with pytest.raises(ResultError, match="no such file"):
        read_per_image(tmp_path)
    (tmp_path / "per_image.csv").write_text("id,success\na,1\na,0\n")
    with pytest.raises(ResultError, match="appears twice"):
        read_per_image(tmp_path)


def test_atomic_writes_leave_nothing_half_written(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "one")
    with pytest.raises(ZeroDivisionError):
        from vergnet.io import atomic_write

        atomic_write(tmp_path / "a.txt", lambda temp: (open(temp, "w").write("two"), 1 / 0))
    assert (tmp_path / "a.txt").read_text() == "one"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    with pytest.raises(KeyboardInterrupt), publish_dir(tmp_path / "ds") as scratch:
        (scratch / "x").write_text("partial")
        raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    with publish_dir(tmp_path / "ds") as scratch:
        (scratch / "x").write_text("done")
    assert (tmp_path / "ds" / "x").read_text() == "done"
