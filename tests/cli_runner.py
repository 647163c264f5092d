"""The tmrac command run as a user would: a subprocess of this interpreter, Agg backend."""

import os
import subprocess
import sys


def cli(*args, cwd=None, **kw):
    """``python -m tmrac.cli ARGS`` with captured text output (120 s at most)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run(
        [sys.executable, "-m", "tmrac.cli", *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        **kw,
    )
