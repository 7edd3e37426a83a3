"""Batched optimal-force solves: microseconds per problem of ``ForceSolver.solve_batch``.

    python experiments/bench_batch_solver.py [--reps 30]

The paper grasp at the env's design friction (0.4 * 0.8), each criterion's
solver warmed up on 2000 disturbance-like wrenches (force 0.5-2 N in a
uniform direction, no moment), then batches of N = 64 and 256 fresh such
wrenches; beside each, the same wrenches through single ``solve`` calls in
the same run. Run it on two checkouts to compare them.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from graspgym import presets
from graspgym.forces.solver import ForceSolver
from graspgym.objectives import OBJECTIVES


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--reps", type=int, default=30, help="batches per measurement")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    rng = np.random.default_rng(args.seed)
    grasp = presets.paper().with_mu(0.32)

    def wrenches(k):
        t, m = rng.uniform(0, 2 * np.pi, k), rng.uniform(0.5, 2.0, k)
        return np.column_stack([m * np.cos(t), m * np.sin(t), np.zeros(k)])

    print(f"{'criterion':10s} {'N':>5s} {'batch us/problem':>17s} {'single us/call':>15s}")
    for objective in OBJECTIVES:
        solver = ForceSolver(grasp, objective).warm_up(wrenches(2000))
        for n in (64, 256):
            solver.solve_batch(wrenches(n))  # loads every compiled kernel
            batch = single = 0.0
            for _ in range(args.reps):
                W = wrenches(n)
                t0 = time.perf_counter()
                solver.solve_batch(W)
                batch += time.perf_counter() - t0
                t0 = time.perf_counter()
                for w in W:
                    solver.solve(w)
                single += time.perf_counter() - t0
            per = args.reps * n
            print(f"{objective:10s} {n:5d} {batch / per * 1e6:17.2f} {single / per * 1e6:15.2f}")


if __name__ == "__main__":
    main()
