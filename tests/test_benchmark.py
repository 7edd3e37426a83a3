"""experiments/benchmark.py: the plan, the command line's checks, and a tiny
end-to-end run into a tmp dir (a rerun skips every finished unit)."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BLIND = "graspgym/ThreeFingerBlind-v0"
NOMINAL = "graspgym/ThreeFinger-v0"
FRONTIER_KEYS = {"design_friction", "success", "success_ci", "force_norm", "force_norm_ci", "objective_ratio"}
CELL_KEYS = {
    "algo", "warm_start", "seeds", "env_steps", "success_iqm", "success_ci", "force_norm_iqm",
    "force_norm_ci", "objective_ratio_iqm", "normalized_return_iqm", "dominated_by",
}  # fmt: skip


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("benchmark", ROOT / "experiments" / "benchmark.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["benchmark"] = module  # Ray pickles its functions by value from here
    spec.loader.exec_module(module)
    return module


def test_the_plan_trains_every_cell_on_five_seeds_after_the_frontier(bench):
    units = bench.plan(bench.TASKS, bench.CELLS, bench.SEEDS)
    for task in bench.TASKS:
        mine = [u for u in units if u["task"] == task]
        assert mine[0]["kind"] == "frontier" and mine[-1]["kind"] == "expert_robustness"
        for cell in bench.CELLS:
            assert sorted(u["seed"] for u in mine if u.get("cell") == cell) == [0, 1, 2, 3, 4]
    assert (
        bench.BUDGETS["ppo"] == bench.BUDGETS["recurrent_ppo"] == 1_000_000
        and bench.BUDGETS["sac"] == 300_000
    )


def test_the_plan_sweeps_the_oracle_where_the_task_hides_something(bench):
    units = bench.plan(bench.TASKS, [], 1)
    oracles = [u["task"] for u in units if u["kind"] == "oracle"]
    assert oracles == [t for t in bench.TASKS if t != "graspgym/ThreeFinger-v0"]
    lagged = [u["task"] for u in units if u["kind"] == "lagged_oracle"]
    assert lagged == [BLIND, "graspgym/ThreeFingerDelay-v0"]  # Uncertain's wrench is observed
    assert units.index({"kind": "oracle", "task": BLIND}) < units.index({"kind": "random", "task": BLIND})


def test_the_training_command_is_agents_train_with_the_cells_arguments(bench, tmp_path):
    unit = {"kind": "seed", "task": BLIND, "cell": "ppo_fs4-none", "seed": 3}
    cmd = bench._train_command(unit, bench.Settings.make(), tmp_path / "m", tmp_path / "l")
    assert cmd[1:3] == ["-m", "agents.train"]
    text = " ".join(cmd)
    assert "--algo ppo --frame-stack 4 --warm-start none" in text and "--timesteps 1000000 --seed 3" in text
    unit = {"kind": "seed", "task": BLIND, "cell": "sac-none", "seed": 0}
    assert "--timesteps 10000" in " ".join(
        bench._train_command(unit, bench.Settings.make(True), tmp_path, tmp_path)
    )


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seeds", "0"], "--seeds must be a whole number >= 1, got 0"),
        (["--task", "graspgym/Nope-v0"], "unknown task 'graspgym/Nope-v0'"),
        (["--algo", "dqn"], "unknown algorithm 'dqn'"),
        (["--episodes", "0"], "--episodes must be"),
        (["--cell", "ppo-bc"], "unknown cell 'ppo-bc'"),
    ],
)
def test_bad_arguments_are_one_line_and_status_2(bench, capsys, tmp_path, argv, message):
    assert bench.main(["--out", str(tmp_path), "--docs", "", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not any(tmp_path.iterdir())  # nothing ran


@pytest.mark.parametrize(
    "argv, docs",
    [
        ([], "docs/benchmark.md"),
        (["--quick"], None),
        (["--quick", "--docs", "q.md"], "q.md"),
        (["--docs", ""], None),
    ],
)
def test_only_the_full_run_writes_the_docs_page_by_default(bench, monkeypatch, tmp_path, argv, docs):
    """``--quick`` is a smoke run: it leaves docs/benchmark.md (the full run's page) alone."""
    seen = {}

    def fake_run(out, tasks, cells, seeds, settings, ray_address, docs, *rest, **kw):
        seen["docs"] = docs
        return {"ran": [], "skipped": [], "summary": "s"}

    monkeypatch.setattr(bench, "run_benchmark", fake_run)
    assert bench.main(["--out", str(tmp_path), *argv]) == 0
    assert seen["docs"] == docs


def _columns(table: list[str], label: str) -> list[str]:
    """The per-task entries of the headline's row ``label``."""
    (row,) = [r for r in table if r.startswith(f"| {label} |")]
    return [c.strip() for c in row.strip(" |").split("|")][1:]


def test_the_headline_names_the_best_setting_and_the_undominated_cells(bench):
    summary = json.loads((ROOT / "experiments/results/benchmark_quick/summary.json").read_text())
    table = bench.headline(summary).splitlines()
    tasks = [t.split("/")[-1] for t in summary["tasks"]]
    assert [c.strip() for c in table[0].strip(" |").split("|")] == tasks
    cells = list(dict.fromkeys(c for e in summary["tasks"].values() for c in e["cells"]))
    assert len(table) == 2 + 2 + len(cells) + any(e.get("winnable") for e in summary["tasks"].values())
    for col, entry in zip(_columns(table, "expert best setting"), summary["tasks"].values()):
        best = max(entry["expert_frontier"], key=lambda p: (p["success"], -p["force_norm"]))
        assert col.startswith(f"{best['success']:.2f} / {best['force_norm']:.2f} at mu_d ")
    for name in cells:
        seeds = max(e["cells"][name]["seeds"] for e in summary["tasks"].values() if name in e["cells"])
        for col, entry in zip(_columns(table, f"{name} (IQM, {seeds} seeds)"), summary["tasks"].values()):
            cell = entry["cells"].get(name)
            if cell is None:
                assert col == "-"
                continue
            assert col.startswith(f"{cell['success_iqm']:.2f} / {cell['force_norm_iqm']:.2f}")
            assert col.endswith(", dominated" if cell["dominated_by"] else ", not dominated")


def test_the_headline_states_each_oracles_verdict(bench):
    summary = json.loads((ROOT / "experiments/results/benchmark/summary.json").read_text())
    table = bench.headline(summary).splitlines()
    assert table[-1].startswith("| oracle bound |")
    for bound, entry in zip(_columns(table, "oracle bound"), summary["tasks"].values()):
        verdicts = [w for w in (entry.get("winnable"), entry.get("lagged_oracle", {}).get("winnable")) if w]
        assert bound.count("told ") == len(verdicts) and (bound == "-") == (not verdicts)
        for w in verdicts:
            assert f"{w['force_ratio']:.2f}x, {w['verdict']}" in bound


TINY = dict(quick=True, episodes=8, robust_episodes=4, budgets={"ppo": 20_000, "sac": 300})


@pytest.mark.long
def test_tiny_benchmark_writes_the_schema_and_a_rerun_skips_finished_units(bench, tmp_path):
    settings = bench.Settings.make(**TINY)
    kwargs = dict(tasks=[BLIND], cells=["ppo-none"], seeds=1, settings=settings, log=lambda *_: None)
    docs = tmp_path / "docs" / "benchmark.md"
    first = bench.run_benchmark(tmp_path / "out", docs=str(docs), **kwargs)
    assert len(first["ran"]) == 6 and not first["skipped"]  # frontier, 2 oracles, random, a seed, robustness
    summary = json.loads(Path(first["summary"]).read_text())
    task = summary["tasks"][BLIND]
    assert task["expert_frontier"] and all(FRONTIER_KEYS <= set(p) for p in task["expert_frontier"])
    assert task["oracle_frontier"] and all(FRONTIER_KEYS <= set(p) for p in task["oracle_frontier"])
    assert task["winnable"]["verdict"] in ("winnable", "not winnable")
    cell = task["cells"]["ppo-none"]
    assert CELL_KEYS <= set(cell) and cell["seeds"] == 1 and cell["warm_start"] == "none"
    assert cell["env_steps"] >= 20_000
    lo, hi = cell["success_ci"]
    assert lo <= cell["success_iqm"] <= hi
    dom = cell["dominated_by"]
    if dom is not None:  # the rule: an expert setting with no more force, success within the interval
        assert dom["force_norm"] <= cell["force_norm_iqm"]
    rob = task["robustness"]
    assert "nominal" in rob["conditions"] and "ppo-none" in rob["conditions"]["nominal"]
    assert all(b["cell"] == "ppo-none" for b in rob["behind"])
    out = tmp_path / "out"
    assert (out / "frontier_ThreeFingerBlind-v0.png").exists() and (out / "profiles.png").exists()
    page = docs.read_text()
    assert "# Learning benchmark (quick run)" in page and f"{cell['force_norm_iqm']:.2f}" in page
    assert "(../out/frontier_ThreeFingerBlind-v0.png)" in page

    stamps = {p: Path(p).stat().st_mtime_ns for p in first["ran"]}
    again = bench.run_benchmark(tmp_path / "out", **kwargs)
    assert not again["ran"] and sorted(again["skipped"]) == sorted(first["ran"])
    assert all(Path(p).stat().st_mtime_ns == t for p, t in stamps.items())
    assert json.loads(Path(again["summary"]).read_text())["tasks"] == summary["tasks"]  # seeded intervals
    random_run = out / "runs" / "ThreeFingerBlind-v0" / "random.json"
    random_run.unlink()
    third = bench.run_benchmark(tmp_path / "out", **kwargs)
    assert third["ran"] == [str(random_run)]
    other = bench.Settings.make(**{**TINY, "episodes": 9})
    with pytest.raises(bench.SettingsMismatch, match="another --out"):
        bench.run_benchmark(tmp_path / "out", **{**kwargs, "settings": other})
    # another cell's finished seed in --out: a run of ppo-none alone keeps it in the summary
    seed = json.loads((out / "runs" / "ThreeFingerBlind-v0" / "ppo-none" / "seed0.json").read_text())
    bench._write_atomic(
        out / "runs" / "ThreeFingerBlind-v0" / "td3-none" / "seed0.json", {**seed, "cell": "td3-none"}
    )
    assert bench.finished(out) == ({BLIND}, {"ppo-none", "td3-none"})
    fourth = bench.run_benchmark(tmp_path / "out", **kwargs)
    assert not fourth["ran"]
    assert set(json.loads(Path(fourth["summary"]).read_text())["tasks"][BLIND]["cells"]) == {
        "ppo-none",
        "td3-none",
    }


@pytest.mark.long
def test_a_seed_run_as_a_ray_task_equals_the_local_run(bench, tmp_path):
    ray = pytest.importorskip("ray")
    settings = bench.Settings.make(**TINY)
    unit = {"kind": "seed", "task": BLIND, "cell": "ppo-none", "seed": 0}
    local = bench.run_unit(unit, settings, str(tmp_path / "local"))
    try:
        ((_, remote),) = bench._map_units(
            [unit], settings, str(tmp_path / "ray"), "local", False, lambda *_: 0
        )
    finally:
        ray.shutdown()
    assert remote["result"]["eval"] == local["result"]["eval"]
    assert remote["result"]["robustness"] == local["result"]["robustness"]


def test_the_cost_sums_the_units_and_schedules_them_longest_first(bench, tmp_path):
    """Five units of 3, 3, 2, 2 and 2 s: 12 s in all; longest first on 2 processes the loads
    go 3/3, 5/3, 5/5, 7/5, so 7 s (the best schedule: 6 s; Graham's bound 4/3 holds)."""
    times = {"frontier": 3.0, "ppo-none/seed0": 3.0, "ppo-none/seed1": 2.0, "sac-none/seed0": 2.0}
    for name, t in times.items():
        cell = name.split("/")[0] if "/" in name else None
        unit = {"kind": "seed" if cell else name, "task": BLIND, "cell": cell, "wall_time_s": t}
        bench._write_atomic(tmp_path / "runs" / "ThreeFingerBlind-v0" / f"{name}.json", unit)
    other = {"kind": "random", "task": BLIND, "wall_time_s": 2.0}
    bench._write_atomic(tmp_path / "runs" / "ThreeFingerBlind-v0" / "random.json", other)
    bench._write_atomic(tmp_path / "runs" / "ThreeFinger-v0" / "random.json", {**other, "task": NOMINAL})
    cost = bench.run_cost(tmp_path, (BLIND,))
    assert cost["units"] == 5 and cost["wall_time_s"] == 12.0 and cost["makespan_s"] == 7.0
    assert cost["by"]["ppo-none"] == {"units": 2, "wall_time_s": 5.0, "median_s": 2.5}
    assert set(cost["by"]) == {"frontier", "random", "ppo-none", "sac-none"}
    assert bench.run_cost(tmp_path, (BLIND, NOMINAL))["units"] == 6
    page = "\n".join(bench._cost_section({"cost": cost}))
    assert "The 5 finished units took 0.00 h" in page and "| ppo-none | 2 | 2 | 0.00 |" in page


WINNABLE_KEYS = {"oracle", "force_ratio", "verdict", "evidence", "expert_best", "not_beaten"}


def test_oracle_only_merges_the_oracle_into_the_summary_and_trains_nothing(bench, tmp_path, capsys):
    out, docs = tmp_path / "out", tmp_path / "page.md"
    assert bench.main(["--out", str(out), "--docs", "", "--oracle-only"]) == 2  # no summary to merge into
    assert "does not exist: run the benchmark first" in capsys.readouterr().err
    settings = bench.Settings.make(quick=True, episodes=4, robust_episodes=2)
    units = [{"kind": "frontier", "task": BLIND}, {"kind": "random", "task": BLIND}]
    bench.run_units(out, units, settings, log=lambda *_: None, command="the first run")
    before = json.loads(bench.aggregate(out, [BLIND], tuple(bench.CELLS), settings, None, "the first run")
                        .read_text())  # fmt: skip
    assert "winnable" not in before["tasks"][BLIND]
    argv = ["--out", str(out), "--docs", str(docs), "--oracle-only"]
    assert bench.main(argv) == 0
    after = json.loads((out / "summary.json").read_text())
    task = after["tasks"][BLIND]
    assert task["expert_frontier"] == before["tasks"][BLIND]["expert_frontier"]
    assert after["settings"] == before["settings"] and after["command"] == "the first run"
    assert after["oracle_command"] == "python experiments/benchmark.py " + " ".join(argv)
    assert task["oracle_told"] == ["wrench"] and all(p["oracle"] for p in task["oracle_frontier"])
    assert len(task["oracle_frontier"]) == len(settings["factors"])  # the same sweep
    lagged = task["lagged_oracle"]
    assert lagged["lag"] == 1 and lagged["told"] == ["wrench 1 step old"]
    assert all(p["oracle_lag"] == 1 for p in lagged["frontier"]) and WINNABLE_KEYS <= set(lagged["winnable"])
    assert all(FRONTIER_KEYS <= set(p) for p in task["oracle_frontier"])
    win = task["winnable"]
    assert WINNABLE_KEYS <= set(win) and win["verdict"] in ("winnable", "not winnable")
    best = max(
        task["expert_frontier"] + [task["expert_default"]], key=lambda p: (p["success"], -p["force_norm"])
    )
    assert win["force_ratio"] == pytest.approx(win["oracle"]["force_norm"] / best["force_norm"])
    page = docs.read_text()
    assert "## Which variants can be won" in page and win["evidence"] in page
    assert f"{win['force_ratio']:.3f} | {win['verdict']} |" in page
    assert lagged["winnable"]["evidence"] in page
    assert bench.main(argv) == 0 and "0 oracle units run, 2 already finished" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--task", "graspgym/ThreeFinger-v0"], "graspgym/ThreeFinger-v0 hides nothing"),
        (["--task", "graspgym/ThreeFingerDelay-v0"], "has no frontier of graspgym/ThreeFingerDelay-v0"),
        (["--episodes", "50"], "takes the settings of the summary it merges into and trains nothing"),
        (["--cell", "ppo-none"], "trains nothing; got --cell"),
    ],
)
def test_oracle_only_rejects_bad_input_in_one_line(bench, tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    out.mkdir()
    summary = {"settings": dict(bench.Settings.make(quick=True)), "tasks": {BLIND: {}}}
    (out / "summary.json").write_text(json.dumps(summary))
    assert bench.main(["--out", str(out), "--docs", "", "--oracle-only", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]  # nothing ran
