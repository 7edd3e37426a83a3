"""experiments/bench_learning.py: bad input is one line and exit status 2; the
env part writes its table (the speed figures themselves are the benchmark's)."""

import importlib.util
import json
from pathlib import Path

import pytest

from graspgym.envs.shards import max_workers

ROOT = Path(__file__).resolve().parent.parent


def _bench():
    spec = importlib.util.spec_from_file_location(
        "bench_learning", ROOT / "experiments" / "bench_learning.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--only", "nope"], "--only must be among env, throughput, quality, variants"),
        (["--workers", "0"], "--workers must be from 1 to the"),
        (["--workers", str(max_workers() + 1)], "--workers must be from 1 to the"),
        (["--budget", "1000"], "--budget must reach an evaluation"),
        (["--variant-budget", "1000"], "--variant-budget must reach an evaluation"),
        (["--sbx-python", "/no/such/python"], "--sbx-python: no file"),
        (["--rounds", "0"], "--rounds must be >= 1, got 0"),
        (["--variant-seeds", "0"], "--variant-seeds must be >= 1, got 0"),
    ],
)
def test_bad_input_is_one_line_and_status_2(argv, message, capsys, tmp_path):
    assert _bench().main([*argv, "--out", str(tmp_path), "--work", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not list(tmp_path.iterdir())


def test_env_part_writes_the_results_and_the_table(tmp_path):
    workers = min(2, max_workers())
    bench = _bench()
    argv = ["--only", "env", "--quick", "--workers", str(workers), "--out", str(tmp_path)]
    argv += ["--work", str(tmp_path)]
    assert bench.main(argv) == 0
    results = json.loads((tmp_path / "bench_learning.json").read_text())
    assert [r["num_envs"] for r in results["env"]] == [64] + [256] * (1 + 4 * 3)  # 3 alternating rounds
    assert [r["workers"] for r in results["env"][2:6]] == [1, workers, 1, workers]
    assert all(r["env_steps_per_s"] > 0 for r in results["env"]) and results["workers_speedup"] > 0
    assert results["workers_speedup_rollouts"] > 0
    table = (tmp_path / "bench_learning.md").read_text()
    assert "Env alone" in table and f"{workers} workers / 1 worker" in table
