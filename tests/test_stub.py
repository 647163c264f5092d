"""The type stub of the compiled module matches what it exports (mypy's stubtest)."""

import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))


def test_core_stub_matches_the_compiled_module():
    pytest.importorskip("mypy.stubtest")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy.stubtest",
            "tmrac._core",
            "--allowlist",
            os.path.join(HERE, "stubtest_allowlist.txt"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
