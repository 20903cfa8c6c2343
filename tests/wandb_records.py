"""Read an offline wandb run file (``run-*.wandb``) without the wandb service, for tests.

Current wandb writes offline runs only in its binary log (LevelDB-style blocks of protobuf
``Record``s); the JSON summary appears after a sync. This reads the records back.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path

from wandb.proto import wandb_internal_pb2

BLOCK = 32768
HEADER = 7  # ":W&B" + 2-byte magic + 1-byte version; each record: crc u32, length u16, type u8


def read_records(path: str | Path) -> list:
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
        data = raw[pos + HEADER : pos + HEADER + length]
        pos += HEADER + length
        if kind == 0 and length == 0:
            break
        if kind in (1, 4):  # full record, or the last piece of one
            record = wandb_internal_pb2.Record()
            record.ParseFromString(buf + data)
            out.append(record)
            buf = b""
        else:  # first / middle pieces
            buf = data if kind == 2 else buf + data
    return out


def summarize(path: str | Path, wait_s: float = 60.0) -> dict:
    """{"history": set of logged keys, "config": set of config keys, "run": the run record}.

    Waits (up to ``wait_s``) for the run's exit record: wandb's writer can flush the file a moment
    after ``wandb.finish()`` returns, and a loaded machine makes that moment long.
    """
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        try:
            if any(r.WhichOneof("record_type") == "exit" for r in read_records(path)):
                break
        except Exception:  # a record still being written
            pass
        time.sleep(0.2)
    history, config, run = set(), set(), None
    for r in read_records(path):
        kind = r.WhichOneof("record_type")
        if kind == "history":
            history.update(i.key or "/".join(i.nested_key) for i in r.history.item)
        elif kind == "config":
            config.update(i.key or "/".join(i.nested_key) for i in r.config.update)
        elif kind == "run":
            run = r.run
    return {"history": history, "config": config, "run": run}
