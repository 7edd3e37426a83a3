"""experiments/bench_instructions.py: bad arguments are one line naming the argument."""

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "experiments" / "bench_instructions.py"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--against", "/nonexistent"], "--against /nonexistent is not a graspgym checkout"),
        (["--resets", "0"], "--resets must be at least 1, got 0"),
        (["--steps", "-2"], "--steps must be at least 1, got -2"),
    ],
)
def test_bad_arguments_exit_with_one_line(args, message):
    out = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)
    assert out.returncode == 1 and message in out.stderr and out.stderr.count("\n") == 1
