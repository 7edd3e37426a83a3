"""Solver benchmark: ``graspgym bench``.

Per-call time of :func:`graspgym.solve_forces` on the paper grasp for random
unit force directions (after a warm-up on other directions), against
cvxpy's parametrized path for the same programs (built once, a
``Parameter`` for the wrench, re-solved with Clarabel; minimax as LP then
tie-break QP), measured in the same run; then a 3600-direction sweep of all
three criteria through the batched path; then the four-fingered spatial
grasp ``cube_four`` with exact second-order cones, for random wrenches (a
unit force in a uniform direction and a moment with N(0, 0.1^2) components;
100 calls first, so every compiled kernel is loaded), against cvxpy's path
for the same cone programs; last, a new grasp every call (the grasps of
``RandomGrasp-v0``'s levels, as a grasp planner scoring candidates meets
them): a solver built and its first wrench solved, and the norm's first
answer from :class:`~graspgym.forces.deferred.DeferredNormSolver` (the
solver built only where Clarabel answers, as ``RandomGrasp-v0`` meets a
level), against cvxpy's path built and solved once per grasp. Every timed loop starts after a full
garbage collection. cvxpy is needed only here.
"""

from __future__ import annotations

import gc
import json
import time
from pathlib import Path

import numpy as np

from .. import checks, presets
from ..forces.deferred import DeferredNormSolver
from ..forces.solver import ForceSolver
from ..objectives import OBJECTIVES

__all__ = ["main", "cvxpy_path"]


def cvxpy_path(grasp, objective):
    """A callable ``wrench -> f_n`` solving the program with cvxpy."""
    try:
        import cvxpy as cp
    except ImportError as exc:
        raise ImportError("the benchmark's reference needs cvxpy: pip install 'graspgym[test]'") from exc
    G = grasp.grasp_matrix()
    n, d = grasp.n, grasp.dim
    f = cp.Variable(d * n)
    w = cp.Parameter(G.shape[0])
    fn = f[0::d]
    cons = [G @ f == -w, fn >= 0]
    if d == 2:
        cons.append(cp.abs(f[1::2]) <= cp.multiply(grasp.mu, fn))
    else:
        cons += [cp.SOC(c.mu * fn[i], f[d * i + 1 : d * i + d]) for i, c in enumerate(grasp.contacts)]
    if objective == "norm":
        probs = [cp.Problem(cp.Minimize(cp.sum_squares(fn)), cons)]
    elif objective == "entropy":
        probs = [cp.Problem(cp.Minimize(cp.sum(-cp.entr(fn) - fn + 1)), cons)]
    else:
        t = cp.Variable()
        level = cp.Parameter()
        probs = [
            cp.Problem(cp.Minimize(t), cons + [fn <= t]),
            cp.Problem(cp.Minimize(cp.sum_squares(fn)), cons + [fn <= level]),
        ]

    def solve(wrench):
        w.value = np.asarray(wrench, float)
        probs[0].solve(solver=cp.CLARABEL)
        if objective == "minimax":
            level.value = float(t.value) * (1 + 1e-7) + 1e-9
            probs[1].solve(solver=cp.CLARABEL)
        return np.asarray(fn.value)

    return solve


def _per_call(fn, wrenches) -> float:
    """Mean seconds per ``fn(w)``, timed after a full garbage collection: a loop of a few
    milliseconds would otherwise carry a whole collection of the process's objects
    (cvxpy's problem trees among them: some 50 ms here) into a few microseconds a call."""
    import warnings

    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    gc.collect()
    t0 = time.perf_counter()
    for w in wrenches:
        fn(w)
    return (time.perf_counter() - t0) / len(wrenches)


def _table(grasp, wrenches, calls, reference_calls, warm) -> dict:
    """Per-call times of the three criteria on ``grasp`` beside cvxpy's path."""
    results = {}
    print(f"{'criterion':<10}{'graspgym [us]':>15}{'cvxpy [us]':>13}{'speed-up':>10}{'first call [ms]':>17}")
    for objective in OBJECTIVES:
        solver = ForceSolver(grasp, objective)
        t0 = time.perf_counter()
        solver.solve(wrenches(1)[0])
        first = time.perf_counter() - t0
        solver.warm_up(wrenches(warm))
        ours = _per_call(solver.solve, wrenches(calls))
        ref = cvxpy_path(grasp, objective)
        ref(wrenches(1)[0])  # compile
        theirs = _per_call(ref, wrenches(reference_calls))
        results[objective] = {
            "us_per_call": ours * 1e6,
            "cvxpy_us_per_call": theirs * 1e6,
            "speedup": theirs / ours,
            "first_call_ms": first * 1e3,
        }
        row = f"{objective:<10}{ours * 1e6:>15.1f}{theirs * 1e6:>13.0f}{theirs / ours:>9.0f}x"
        print(f"{row}{first * 1e3:>17.1f}")
    return results


def _new_grasps(grasps, wrenches, reference_grasps: int) -> dict:
    """Per-grasp time of a new solver's first answer on each of ``grasps``, beside
    cvxpy's path built and solved once for each of the first ``reference_grasps``."""
    import warnings

    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    results = {}
    print(f"{'criterion':<10}{'graspgym [us]':>15}{'cvxpy [us]':>13}{'speed-up':>10}")
    sets = {}
    for objective in OBJECTIVES:
        W = sets[objective] = wrenches(len(grasps))
        gc.collect()  # as _per_call
        t0 = time.perf_counter()
        for g, w in zip(grasps, W):
            ForceSolver(g, objective).solve(w)
        ours = (time.perf_counter() - t0) / len(grasps)
        gc.collect()
        t0 = time.perf_counter()
        for g, w in zip(grasps[:reference_grasps], W):
            cvxpy_path(g, objective)(w)
        theirs = (time.perf_counter() - t0) / reference_grasps
        results[objective] = {
            "us_per_grasp": ours * 1e6,
            "cvxpy_us_per_grasp": theirs * 1e6,
            "speedup": theirs / ours,
        }
        print(f"{objective:<10}{ours * 1e6:>15.0f}{theirs * 1e6:>13.0f}{theirs / ours:>9.0f}x")
    gc.collect()
    t0 = time.perf_counter()
    for g, w in zip(
        grasps, sets["norm"]
    ):  # the norm row's wrenches; the solver built only where Clarabel answers
        DeferredNormSolver.of_grasp(g).answer(w)
    ours, theirs = (time.perf_counter() - t0) / len(grasps), results["norm"]["cvxpy_us_per_grasp"] / 1e6
    results["norm, deferred"] = {
        "us_per_grasp": ours * 1e6,
        "cvxpy_us_per_grasp": theirs * 1e6,
        "speedup": theirs / ours,
    }
    print(f"{'norm, deferred':<10}{ours * 1e6:>11.0f}{theirs * 1e6:>13.0f}{theirs / ours:>9.0f}x")
    return results


def main(calls: int = 2000, json_out: str | None = None, reference_calls: int = 150, seed: int = 0) -> int:
    calls = checks.whole("calls", calls, 1)
    reference_calls = checks.whole("reference_calls", reference_calls, 1)
    rng = np.random.default_rng(seed)
    grasp = presets.paper()

    def unit_forces(k):
        t = rng.uniform(0, 2 * np.pi, k)
        return np.column_stack([np.cos(t), np.sin(t), np.zeros(k)])

    results = {"planar": _table(grasp, unit_forces, calls, reference_calls, warm=500)}
    theta = np.radians(np.arange(3600) / 10.0)
    W = np.column_stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)])
    solvers = {o: ForceSolver(grasp, o) for o in OBJECTIVES}
    t0 = time.perf_counter()
    for s in solvers.values():
        s.solve_batch(W)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    for s in solvers.values():
        s.solve_batch(W)
    warm = time.perf_counter() - t0
    results["sweep_3600_all_criteria_s"] = {"cold": cold, "warm": warm}
    print(
        f"3600-direction sweep, all three criteria: {warm:.3f} s (first time, learning regions: {cold:.3f} s)"
    )

    def spatial_wrenches(k):
        f = rng.normal(size=(k, 3))
        return np.hstack([f / np.linalg.norm(f, axis=1, keepdims=True), rng.normal(0.0, 0.1, (k, 3))])

    print("\ncube_four (4 spatial contacts, exact second-order cones):")
    results["spatial_cube_four"] = _table(
        presets.cube_four(), spatial_wrenches, max(calls // 4, 100), reference_calls, warm=100
    )
    from ..envs.levels import draw_level

    count = max(calls // 10, 20)
    grasps = [draw_level(3 * 10**6 + k).grasp for k in range(count)]  # levels no other row met
    first, w = grasps[0], unit_forces(1)[0]  # the compiled kernels, loaded
    ForceSolver(first).solve(w)
    DeferredNormSolver.of_grasp(first).answer(w)
    print(f"\na new grasp every call ({count} RandomGrasp-v0 level grasps, a new solver's first answer):")
    results["new_grasp_per_call"] = _new_grasps(grasps[1:], unit_forces, max(reference_calls // 10, 5))
    if json_out:
        path = Path(json_out)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2))
    return 0
