"""The one way tests run the project's command-line programs: a fresh interpreter, from the root.

``run("train.py", *overrides)`` runs ``src/train.py``; ``run("-m", "vergnet.data.synthetic", ...)``
a module; ``run("-c", code)`` a snippet. With ``ok=True`` (the default) a non-zero exit fails the
test and shows the end of stderr; ``ok=False`` returns the finished process for tests of errors.
``extra_path`` puts folders (e.g. tests/, for test-only callbacks) on the child's PYTHONPATH.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def command(program: str, *args: str) -> list[str]:
    """The argv: ``src/<program>`` for a script name, else the interpreter flag (-m / -c)."""
    if program.endswith(".py"):
        return [sys.executable, str(ROOT / "src" / program), *map(str, args)]
    return [sys.executable, program, *map(str, args)]


def run(
    program: str,
    *args,
    ok: bool = True,
    timeout: float = 600,
    extra_path: list[Path] | None = None,
    env: dict | None = None,
) -> subprocess.CompletedProcess:
    """Run a program to the end (see the module docstring)."""
    child_env = {**os.environ, **(env or {})}
    if extra_path:
        parts = [*map(str, extra_path), child_env.get("PYTHONPATH", "")]
        child_env["PYTHONPATH"] = os.pathsep.join(p for p in parts if p)
    done = subprocess.run(
        command(program, *args),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=child_env,
    )
    if ok:
        assert done.returncode == 0, (
            f"{program} exited with {done.returncode}:\n{done.stderr[-4000:]}"
        )
    return done
