"""Instructions per RandomGrasp-v0 reset and vector step, counted by callgrind.

    python experiments/bench_instructions.py [--resets 200] [--steps 70] [--against TREE ...]

Wall-clock figures move by a quarter or more from run to run on a shared
machine; instruction counts do not (valgrind's callgrind counts the same
total for the same code, inputs and libraries, whatever else runs). Each
measurement runs this script in a child process under ``valgrind
--tool=callgrind`` with collection off until the timed part starts
(``callgrind_control -i on``), so imports, compilation and warm-up are not
counted:

* ``reset``: ``--resets`` single-env ``reset()`` calls of
  ``gym.make("graspgym/RandomGrasp-v0")``, a new level every time
  (``num_levels = 0``; the same levels in every run): instructions per reset;
* ``x64``: ``--steps`` steps of ``gym.make_vec(..., num_envs=64)`` with
  random actions (seeded: the same episodes in every run), autoresets
  included: instructions per env step.

``--against TREE`` (a checkout of another commit, e.g. ``git worktree add
/tmp/old <commit>``) measures the same in that tree (``PYTHONPATH=TREE``,
this venv's packages) in the same run, and prints this tree's count over
it. Each measurement takes a few minutes (valgrind runs Python some 50
times slower); they run one after another. Needs ``valgrind`` (Debian's
package).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _collect(on: bool) -> None:
    subprocess.run(["callgrind_control", "-i", "on" if on else "off", str(os.getpid())], capture_output=True)


def child(kind: str, count: int) -> None:
    """The measured part (in the child, under callgrind)."""
    import gymnasium as gym

    import graspgym  # noqa: F401

    if kind == "reset":
        env = gym.make("graspgym/RandomGrasp-v0", start_level=10**7)
        env.reset(seed=0)
        for _ in range(20):
            env.reset()
        _collect(True)
        for _ in range(count):
            env.reset()
        _collect(False)
    else:
        venv = gym.make_vec("graspgym/RandomGrasp-v0", num_envs=64)
        venv.reset(seed=0)
        venv.action_space.seed(0)
        actions = [venv.action_space.sample() for _ in range(count + 10)]
        for a in actions[:10]:
            venv.step(a)
        _collect(True)
        for a in actions[10:]:
            venv.step(a)
        _collect(False)


def measure(tree: Path, kind: str, count: int) -> int:
    """Instructions callgrind counts for ``kind`` in ``tree``."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(tree))
        cmd = [
            "valgrind", "--tool=callgrind", "--instr-atstart=no",
            f"--callgrind-out-file={tmp}/out", sys.executable, __file__, "--child", kind, str(count),
        ]  # fmt: skip
        out = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True)
        found = re.search(r"Collected : (\d+)", out.stderr)
        if out.returncode or not found:
            raise RuntimeError(f"callgrind failed in {tree} ({kind}):\n{out.stderr[-2000:]}")
        return int(found.group(1))


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--child":
        child(sys.argv[2], int(sys.argv[3]))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resets", type=int, default=200)
    parser.add_argument("--steps", type=int, default=70)
    parser.add_argument("--against", type=Path, action="append", default=[], help="a checkout to compare")
    args = parser.parse_args()
    for tree in args.against:
        if not (tree / "graspgym" / "__init__.py").exists():
            sys.exit(f"bench_instructions: --against {tree} is not a graspgym checkout (no graspgym/)")
    for name in ("resets", "steps"):
        if getattr(args, name) < 1:
            sys.exit(f"bench_instructions: --{name} must be at least 1, got {getattr(args, name)}")
    if shutil.which("valgrind") is None:
        sys.exit("bench_instructions: valgrind not found (apt-get install valgrind)")
    rows = (("reset", args.resets, 1, "per new-level reset"), ("x64", args.steps, 64, "per x64 env step"))
    for kind, count, envs, what in rows:
        per = count * envs  # resets, or env steps
        here = measure(ROOT, kind, count) / per
        line = f"{what:22s} {here / 1e3:9.1f}k instructions"
        for tree in args.against:
            there = measure(tree, kind, count) / per
            line += f"   {tree}: {there / 1e3:9.1f}k (this tree {here / there:.3f}x)"
        print(line, flush=True)


if __name__ == "__main__":
    main()
