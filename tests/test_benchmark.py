"""Smoke test of experiments/benchmark.py: tiny budgets into a tmp dir; a
rerun skips the finished runs and only re-aggregates."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOMINAL = "graspgym/ThreeFinger-v0"
TINY_HYPERPARAMS = {
    "ppo": {
        "n_envs": 2,
        "n_steps": 32,
        "batch_size": 32,
        "n_epochs": 1,
        "policy_kwargs": "dict(net_arch=[16])",
    },
    "sac": {"n_envs": 1, "learning_starts": 16, "batch_size": 16, "buffer_size": 1000, "gradient_steps": 1},
}
TINY_WARM = {
    name: {
        "bc": {"expert_steps": 200, "dagger_iterations": 1, "dagger_steps": 100, "epochs": 1},
        "eval": {"freq": 32, "episodes": 1},
    }
    for name in ("ppo", "sac")
}


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("benchmark", ROOT / "experiments" / "benchmark.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_plan_has_three_seeds_for_the_main_algorithm_and_one_for_the_others(bench):
    runs = bench.plan([NOMINAL])
    names = [name for _, name, _ in runs]
    assert names.count("ppo-none") == names.count("ppo-dagger") == 3
    assert names.count("sac-none") == names.count("sac-dagger") == 1
    assert {"expert", "random", "squeeze"} <= set(names)


def test_tiny_benchmark_writes_the_table_and_a_rerun_skips_finished_runs(bench, tmp_path):
    kwargs = dict(
        tasks=[NOMINAL],
        seeds=2,
        scale=1e-3,
        episodes=1,
        hyperparams=TINY_HYPERPARAMS,
        warm=TINY_WARM,
        log=lambda *_: None,
    )
    first = bench.run_benchmark(tmp_path, **kwargs)
    planned = bench.plan([NOMINAL], seeds=2)
    assert len(first["ran"]) == len(planned) and not first["skipped"]
    result = json.loads(Path(first["ran"][-1]).read_text())
    assert result["policy"] == "sac-dagger" and result["env_steps"] == result["rl_env_steps"] + 300
    scratch = json.loads(bench.result_path(tmp_path, NOMINAL, "ppo-none", 1).read_text())
    assert scratch["bc_env_steps"] == 0 and scratch["curve"][0]["step"] == 0
    table = Path(first["table"]).read_text()
    for name in ("expert", "random", "squeeze", "ppo-none", "ppo-dagger", "sac-none", "sac-dagger"):
        assert f"| {name} |" in table
    assert "| ppo-none | 2 |" in table and " ± " in table
    assert (tmp_path / "curves_ThreeFinger-v0.png").exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary[NOMINAL]["expert"]["success_rate"][0] == 1.0

    stamps = {p: Path(p).stat().st_mtime_ns for p in first["ran"]}
    again = bench.run_benchmark(tmp_path, **kwargs)
    assert not again["ran"] and sorted(again["skipped"]) == sorted(first["ran"])
    assert all(Path(p).stat().st_mtime_ns == t for p, t in stamps.items())
    random_run = bench.result_path(tmp_path, NOMINAL, "random", 0)
    random_run.unlink()
    third = bench.run_benchmark(tmp_path, **kwargs)
    assert third["ran"] == [str(random_run)] and random_run.exists()
    with pytest.raises(ValueError, match="ran with .*'scale': 0.001.*another --out"):
        bench.run_benchmark(tmp_path, **{**kwargs, "scale": 2e-3})


def test_bad_arguments_are_one_line_and_status_2(bench, capsys, tmp_path):
    assert bench.main(["--out", str(tmp_path), "--scale", "0"]) == 2
    assert bench.main(["--out", str(tmp_path), "--task", "graspgym/Nope-v0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "--scale must be" in err and "unknown env id" in err
