import csv
import json

import numpy as np
import pytest

import graspgym as gg
from graspgym import presets
from graspgym.cli import main
from graspgym.graphs.sweep import sweep


def test_sweep_matches_single_solves_and_motion_arcs():
    s = sweep(presets.paper(), "norm", step_deg=5)
    assert len(s.theta_deg) == 72
    for i in (0, 18, 45):
        t = np.radians(s.theta_deg[i])
        np.testing.assert_allclose(
            s.normal[i], gg.solve_forces(presets.paper(), (np.cos(t), np.sin(t), 0)).normal, atol=1e-12
        )
    motions = {a["motion"] for a in s.arcs()}
    assert "rotate about A" in motions and "rotate about B" in motions
    assert s.fingers == "force" and "translate along (+0.00, +1.00)" in motions
    held = sweep(presets.paper(), "norm", step_deg=5, fingers="held")
    assert [a["pattern"] for a in held.arcs()] == [a["pattern"] for a in s.arcs()]
    held_motions = {a["pattern"]: a["motion"] for a in held.arcs()}
    assert (
        held_motions["slip/slip/stick"] == "static"
        and held_motions["stick/slip/separate"] == "rotate about A"
    )
    # entropy never separates a finger
    assert all("separate" not in a["pattern"] for a in sweep(presets.paper(), "entropy", step_deg=5).arcs())


def test_sweep_cli_writes_the_documented_csv(tmp_path):
    out = tmp_path / "sweep.csv"
    assert (
        main(["sweep", "--grasp", "paper", "--objective", "norm", "--step-deg", "1", "--out", str(out)]) == 0
    )
    rows = list(csv.reader(out.open()))
    assert rows[0] == (
        "theta_deg,fn1,fn2,fn3,ft1,ft2,ft3,objective,norm,mu_ratio1,mu_ratio2,mu_ratio3,pattern"
    ).split(",")
    assert len(rows) == 361
    held = tmp_path / "held.csv"
    assert main(["sweep", "--step-deg", "1", "--fingers", "held", "--out", str(held)]) == 0
    assert held.read_text() == out.read_text()  # the finger model labels arcs, not rows
    row0 = dict(zip(rows[0], rows[1]))
    assert float(row0["fn2"]) == pytest.approx(1.0) and row0["mu_ratio1"] == "" and row0["mu_ratio3"] == ""
    assert row0["pattern"] == "separate/stick/separate"


def test_solve_cli_takes_a_wrench_that_starts_negative(capsys):
    """``--wrench -0.7071,-0.7071,0`` is a value, not an option (argparse alone refuses it):
    the paper's 225 degree case of docs/model.md."""
    assert (
        main(["solve", "--grasp", "paper", "--objective", "norm", "--wrench", "-0.7071,-0.7071,0", "--json"])
        == 0
    )
    np.testing.assert_allclose(
        json.loads(capsys.readouterr().out)["normal"], [1.5910, 0.8839, 0.0], atol=1e-4
    )


def test_solve_cli_json(capsys):
    assert main(["solve", "--grasp", "paper", "--objective", "entropy", "--wrench", "0,1,0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(data["normal"], [1, 1, 1], atol=1e-12)
    assert data["status"] == "optimal"


@pytest.mark.parametrize(
    "argv, needle",
    [
        (
            ["solve", "--grasp", "cube", "--wrench", "0,1,0"],
            "unknown grasp 'cube'; choose from cube_four, four_finger, paper, two_finger",
        ),
        (["solve", "--objective", "l1", "--wrench", "0,1,0"], "choose from norm, minimax, entropy"),
        (["solve", "--wrench", "0,a,1"], "malformed wrench"),
        (["solve", "--wrench", "1,0"], "shape (3,)"),
        (["sweep", "--objective", "max"], "choose from norm, minimax, entropy"),
        (["sweep", "--fingers", "rigid"], "invalid choice: 'rigid' (choose from 'force', 'held')"),
        (["sweep", "--moment", "nan"], "argument --moment: expected a finite number, got 'nan'"),
        (["motion", "--eps", "inf"], "argument --eps: expected a finite number, got 'inf'"),
        (["bench", "--calls", "0"], "argument --calls: expected a whole number >= 1, got '0'"),
        (["demo", "--episodes", "0"], "episodes must be a whole number >= 1, got 0"),
        (["demo", "--seed", "-1"], "seed must be a whole number >= 0, got -1"),
    ],
)
def test_cli_errors_are_one_line_with_status_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        rc = main(argv)
        raise SystemExit(rc)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_cli_unwritable_output_is_one_line_with_status_2(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(["sweep", "--step-deg", "90", "--out", str(blocker / "x.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert f"graspgym sweep: error: cannot write {blocker}" in err and len(err.splitlines()) == 1


def test_figures_cli_writes_pngs(tmp_path):
    assert main(["figures", "--grasp", "paper", "--out", str(tmp_path), "--step-deg", "2"]) == 0
    names = {p.name for p in tmp_path.glob("*.png")}
    for o in gg.OBJECTIVES:
        assert {f"{o}_forces.png", f"{o}_objective.png", f"{o}_friction.png"} <= names
    assert "criteria.png" in names
    assert (tmp_path / "norm_forces.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_torque_plane_sweep_passes_through_the_pure_moment():
    s = sweep(presets.paper(), "norm", step_deg=90, plane=("fx", "mz"), magnitude=0.5, torque_scale=2.0)
    np.testing.assert_allclose(
        s.solution.wrench, [[0.5, 0, 0], [0, 0, 1.0], [-0.5, 0, 0], [0, 0, -1.0]], atol=1e-12
    )
    np.testing.assert_allclose(s.normal[1], gg.solve_forces(presets.paper(), (0, 0, 1.0)).normal, atol=1e-12)
    with pytest.raises(ValueError, match="plane must name"):
        sweep(presets.paper(), "norm", plane=("fx", "fx"))


def test_figures_cli_torque_plane(tmp_path):
    assert (
        main(
            ["figures", "--objective", "norm", "--plane", "fy,mz", "--step-deg", "5", "--out", str(tmp_path)]
        )
        == 0
    )
    assert (tmp_path / "fy_mz_norm_friction.png").exists() and (tmp_path / "fy_mz_norm_sweep.csv").exists()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["sweep", "--grasp", "cube_four"], "is spatial"),
        (["compare", "--grasp", "cube_four", "--grasp", "paper"], "is spatial"),
        (["solve", "--grasp", "cube_four", "--wrench", "0,0,-1"], "shape (6,)"),
        (["figures", "--grasp", "cube_four", "--moment", "1", "--out", "x"], "--moment sweep planar grasps"),
        (
            ["figures", "--grasp", "cube_four", "--plane", "fx,mz", "--out", "x"],
            "--plane sweep planar grasps",
        ),
        (
            ["figures", "--grasp", "cube_four", "--step-deg", "-1", "--out", "x"],
            "step_deg must be in (0, 180]",
        ),
        (["sweep", "--plane", "fx,mz", "--moment", "1"], "moment must be 0 where the plane"),
    ],
)
def test_cli_spatial_misuse_is_a_one_line_error(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_bench_runs_and_reports_both_grasps(tmp_path, capsys):
    import json

    from graspgym.graphs.bench import main as bench_main

    out = tmp_path / "bench.json"
    assert bench_main(calls=20, json_out=str(out), reference_calls=2) == 0
    data = json.loads(out.read_text())
    for part in ("planar", "spatial_cube_four"):
        assert set(data[part]) == {"norm", "minimax", "entropy"}
        assert all(v["us_per_call"] > 0 and v["speedup"] > 0 for v in data[part].values())
    new = data["new_grasp_per_call"]
    assert set(new) == {"norm", "minimax", "entropy", "norm, deferred"}
    assert all(v["us_per_grasp"] > 0 and v["cvxpy_us_per_grasp"] > 0 for v in new.values())
    out = capsys.readouterr().out
    assert "cube_four" in out and "a new grasp every call" in out


def test_sweep_offsets_and_criteria_figures_say_what_they_hold():
    with pytest.raises(ValueError, match=r"offset must be a finite point \(x, y\)"):
        sweep(presets.paper(), "norm", step_deg=90, offset=(1.0, 0.0, 5.0))
    with pytest.raises(ValueError, match=r"offset must be a finite point \(x, y\)"):
        sweep(presets.paper(), "norm", step_deg=90, offset=1.0)
    from graspgym.graphs.plots import figure_criteria

    sweeps = [sweep(presets.paper(), o, step_deg=30) for o in ("norm", "minimax")]
    title = figure_criteria(sweeps).axes[0].get_title()
    assert "norm, minimax compared" in title and "three" not in title
    with pytest.raises(ValueError, match="at least one sweep"):
        figure_criteria([])
