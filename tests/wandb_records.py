"""Read an offline wandb run file (``run-*.wandb``) without the wandb service, for tests.

Current wandb writes offline runs only in its binary log (LevelDB-style blocks of protobuf
``Record``s); the JSON summary appears after a sync. This reads the records back.

wandb's writer runs in a separate service process and may still be appending after
``wandb.finish()`` returned (issue 12: a test that parsed at once failed now and then under
load), so tests read a run through ``wait_for_run`` / ``finished_run_file``: they poll until the
file holds the run's ``exit`` record, which wandb writes last, and its size has stopped changing.
"""

from __future__ import annotations

import json
import struct
import time
from pathlib import Path

from wandb.proto import wandb_internal_pb2

BLOCK = 32768
HEADER = 7  # ":W&B" + 2-byte magic + 1-byte version; each record: crc u32, length u16, type u8
FULL, FIRST, MIDDLE, LAST = 1, 2, 3, 4


def read_records(path: str | Path) -> list:
    """The complete records of a run file; a record still being written at the end is left out."""
    raw = Path(path).read_bytes()
    if not raw.startswith(b":W&B"):
        raise ValueError(f"{path}: not a wandb run file")
    pos, buf, out = HEADER, b"", []
    while pos + HEADER <= len(raw):
        left = BLOCK - pos % BLOCK
        if left < HEADER:  # block trailer padding
            pos += left
            continue
        _, length, kind = struct.unpack("<IHB", raw[pos : pos + HEADER])
        if kind == 0 and length == 0:
            break
        if pos + HEADER + length > len(raw):  # the writer is mid-record
            break
        data = raw[pos + HEADER : pos + HEADER + length]
        pos += HEADER + length
        if kind in (FULL, LAST):
            record = wandb_internal_pb2.Record()
            record.ParseFromString(buf + data)
            out.append(record)
            buf = b""
        else:
            buf = data if kind == FIRST else buf + data
    return out


def is_finished(path: str | Path) -> bool:
    """Whether the run file holds the ``exit`` record (wandb writes it when the run finishes)."""
    try:
        return any(r.WhichOneof("record_type") == "exit" for r in read_records(path))
    except Exception:  # noqa: BLE001 - a half-written file: not finished yet
        return False


def finished_run_file(path: str | Path, timeout: float = 120.0, poll: float = 0.1) -> Path:
    """Wait until ``path`` is a finished run file whose size is stable; returns it.

    Raises TimeoutError (naming the file and what was missing) after ``timeout`` seconds.
    """
    path = Path(path)
    deadline = time.monotonic() + timeout
    last_size = -1
    while True:
        size = path.stat().st_size if path.is_file() else -1
        if size >= 0 and size == last_size and is_finished(path):
            return path
        if time.monotonic() > deadline:
            state = "no file" if size < 0 else f"{size} bytes, exit record: {is_finished(path)}"
            raise TimeoutError(f"{path}: wandb did not finish writing in {timeout:.0f} s ({state})")
        last_size = size
        time.sleep(poll)


def wait_for_runs(run_root: str | Path, count: int = 1, timeout: float = 120.0) -> list[Path]:
    """The finished ``offline-run-*/run-*.wandb`` files under ``run_root/wandb`` (sorted by start
    time), once there are ``count`` of them and each is finished."""
    deadline = time.monotonic() + timeout
    while True:
        files = sorted(Path(run_root).glob("wandb/offline-run-*/run-*.wandb"))
        if len(files) >= count:
            left = max(1.0, deadline - time.monotonic())
            return [finished_run_file(f, timeout=left) for f in files]
        if time.monotonic() > deadline:
            raise TimeoutError(f"{run_root}: {len(files)} wandb run files, expected {count}")
        time.sleep(0.1)


def _items(items) -> dict:
    """History / summary items -> {key: decoded value}. wandb splits a media value (an image, a
    table) into one item per field with ``nested_key = [key, field]``: those become one dict."""
    out: dict = {}
    for item in items:
        value = json.loads(item.value_json)
        if item.key:
            out[item.key] = value
        elif len(item.nested_key) > 1:
            out.setdefault("/".join(item.nested_key[:-1]), {})[item.nested_key[-1]] = value
        else:
            out["/".join(item.nested_key)] = value
    return out


def summarize(path: str | Path) -> dict:
    """What a run file says.

    {"history": set of logged keys, "config": set of config keys, "config_values": {key: decoded
    value}, "run": the run record,
    "metrics": {name: define_metric record}, "values": {key: [decoded values, in order]} (a
    media value is the dict of its fields: _type, path, width, ...), "summary": {key: last
    decoded summary value}, "artifacts": {name: {entry path: local file}}}. A table holding
    pictures is an artifact: offline, its entries wait in wandb's staging folder until a sync.
    """
    history, config, run, metrics, values, summary = set(), set(), None, {}, {}, {}
    artifacts, config_values = {}, {}
    for r in read_records(path):
        kind = r.WhichOneof("record_type")
        if kind == "history":
            for key, value in _items(r.history.item).items():
                history.add(key)
                values.setdefault(key, []).append(value)
        elif kind == "config":
            for item in r.config.update:
                key = item.key or "/".join(item.nested_key)
                config.add(key)
                config_values[key] = json.loads(item.value_json)
        elif kind == "run":
            run = r.run
        elif kind == "metric":
            metrics[r.metric.name] = r.metric
        elif kind == "summary":
            summary.update(_items(r.summary.update))
        elif kind == "artifact":
            entries = {e.path: e.local_path for e in r.artifact.manifest.contents}
            artifacts[r.artifact.name] = entries
    return {
        "history": history,
        "config": config,
        "config_values": config_values,
        "run": run,
        "metrics": metrics,
        "values": values,
        "summary": summary,
        "artifacts": artifacts,
    }
