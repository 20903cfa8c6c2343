"""What the command-line entry points share: argument hints and errors a user can read.

``preflight(argv)`` looks at the raw arguments before Hydra parses them and explains the
mistakes Hydra's own messages do not: an old address (``data.lowlight.gamma`` is
``lowlight.gamma``), and a path with a space that the shell split in two (quote it).

``user_errors()`` wraps a job: the errors this project raises on purpose (bad data, config,
checkpoint, divergence, a run directory in use) print as one clear line and exit with status 1,
instead of a traceback; ``VERGNET_TRACEBACK=1`` shows the traceback too.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

log = logging.getLogger("vergnet")

# Old addresses -> the one address each parameter has now.
MOVED = {"data.lowlight.": "lowlight.", "enhancement.alpha": "enhancement.exposure_weight"}
MOVED |= {"enhancement.beta": "enhancement.color_weight"}
MOVED |= {"enhancement.gamma": "enhancement.smoothness_weight"}
HYDRA_FLAGS = ("-m", "--multirun", "-c", "--cfg", "-p", "--package", "--help", "-h", "--info")


class UsageError(SystemExit):
    """Raised by ``preflight``: the message is printed, the exit status is 2."""


def preflight(argv: list[str]) -> None:
    """Refuse arguments Hydra would misread, with the fix (see the module docstring)."""
    args = argv[1:]
    for i, arg in enumerate(args):
        key = arg.split("=", 1)[0].lstrip("+~")
        for old, new in MOVED.items():
            if key == old or (old.endswith(".") and key.startswith(old)):
                fixed = new + key[len(old) :] if old.endswith(".") else new
                _usage(
                    f"{key} is now {fixed} (one address per parameter): pass {arg.replace(key, fixed, 1)}"
                )
        if "=" in arg or arg.startswith("-") or i == 0:
            continue
        previous = args[i - 1]
        if "=" in previous and not previous.startswith("-") and previous not in HYDRA_FLAGS:
            k, v = previous.split("=", 1)
            _usage(
                f"{arg!r} is not an override: the shell split a value with a space. Quote it: "
                f"{k}='{v} {arg}'"
            )


def _usage(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    raise UsageError(2)


def _cause(err: BaseException) -> BaseException:
    """Hydra wraps errors raised while instantiating a config node: show the original."""
    from hydra.errors import InstantiationException

    while isinstance(err, InstantiationException) and err.__cause__ is not None:
        err = err.__cause__
    return err


def _expected() -> tuple[type[BaseException], ...]:
    from vergnet.checkpoint import CheckpointError
    from vergnet.data.sample import DataError
    from vergnet.module import TrainingDiverged
    from vergnet.results import ResultError
    from vergnet.runs import RunDirError

    return (ValueError, FileNotFoundError, CheckpointError, DataError, TrainingDiverged,
            ResultError, RunDirError)  # fmt: skip


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn the project's deliberate errors into one logged line and exit status 1."""
    from hydra.errors import InstantiationException

    try:
        yield
    except (InstantiationException, *_expected()) as err:
        cause = _cause(err)
        if os.environ.get("VERGNET_TRACEBACK") == "1" or not isinstance(cause, _expected()):
            raise
        message = str(cause).strip() or type(cause).__name__
        _to_log_files(f"{type(cause).__name__}: {message}")
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(1) from None


def _to_log_files(message: str) -> None:
    """The error into the run's log file (train.log, eval.log, ...) only: the console already
    gets the one ``error:`` line."""
    record = log.makeRecord(log.name, logging.ERROR, __file__, 0, message, None, None)
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.FileHandler):
            handler.handle(record)
