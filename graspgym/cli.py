"""The ``graspgym`` command.

    graspgym solve   --grasp paper --objective entropy --wrench 0,-1,0 [--json]
    graspgym sweep   --grasp paper --objective norm --step-deg 1 --out sweep.csv
    graspgym figures --grasp paper --out DIR
    graspgym quality --grasp paper
    graspgym compare --grasp two_finger --grasp paper --grasp four_finger --out DIR
    graspgym motion  --grasp paper --objective norm [--fingers held] [--json F] [--out DIR]
    graspgym bench   [--calls 2000]
    graspgym demo    --out DIR     (added by the ``agents`` package, see COMMANDS_GROUP;
                                    needs the extra: pip install "graspgym[rl]")

Bad arguments print one line naming the valid choices and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from importlib.metadata import PackageNotFoundError, distribution, entry_points, requires

import numpy as np

from . import checks, presets
from .objectives import OBJECTIVES
from .quality import FINGER_MODELS

__all__ = ["main", "COMMANDS_GROUP", "missing_requirements"]

COMMANDS_GROUP = (
    "graspgym.commands"  # entry points ``name = "module:add_command"``, each given the subparsers
)
RL_INSTALL = 'pip install "graspgym[rl]"'  # the extra that the ``agents`` commands (demo) need
NEGATIVE_LIST = re.compile(r"^-\.?\d.*,")  # a comma list of numbers that starts negative: -0.7,0,1
PLANAR_STEP, SPHERE_STEP = 0.5, 5.0  # figures' default steps [deg]: a planar sweep, a spatial grasp's sphere
PLANAR_ONLY = {"moment": 0.0, "plane": ("fx", "fy"), "fingers": "force"}  # figures' planar options, defaults


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _grasp(name: str):
    try:
        return presets.get(name)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _objective(name: str) -> str:
    if name not in OBJECTIVES:
        raise argparse.ArgumentTypeError(f"unknown objective {name!r}; choose from {', '.join(OBJECTIVES)}")
    return name


def _wrench(text: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"malformed wrench {text!r}; expected comma-separated numbers like 0,-1,0"
        ) from None
    if not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"wrench {text!r} must be finite")
    return values


def _cmd_solve(args) -> int:
    from .forces.solver import solve_forces

    sol = solve_forces(args.grasp, args.wrench, args.objective, f_ref=args.f_ref)
    if args.json:
        print(json.dumps(sol.as_dict(), indent=2))
        return 0
    from .quality import contact_names

    print(f"grasp {args.grasp.name}, criterion {sol.criterion}, wrench {sol.wrench.tolist()}: {sol.status}")
    if sol.status == "inaccurate":
        print(f"  relative violation {sol.violation:.1e} ({'usable' if sol.usable else 'not usable'})")
    if sol.usable:
        for name, fn, ft, r, s in zip(
            contact_names(args.grasp.n), sol.normal, sol.tangential, sol.mu_ratio, sol.states
        ):
            ratio = "   -  " if np.isnan(r) else f"{r:6.4f}"
            print(
                f"  contact {name}: f_n = {fn:8.5f}  f_t = {float(np.linalg.norm(ft)):8.5f}  "
                f"mu/mu_s = {ratio}  {s}"
            )
        print(f"  objective = {sol.objective:.6g}  ||f_n|| = {sol.norm:.6g}  residual = {sol.residual:.1e}")
    return 0


def _number(text: str) -> float:
    """A finite float (argparse's ``float`` takes ``nan`` and ``inf``)."""
    try:
        return checks.finite("number", text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}") from None


def _count(text: str) -> int:
    """A whole number >= 1 (argparse's type)."""
    try:
        return checks.whole("count", text, 1)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None


def _plane(text: str) -> tuple[str, str]:
    plane = tuple(v.strip() for v in text.split(","))
    if len(plane) != 2 or plane[0] == plane[1] or not set(plane) <= {"fx", "fy", "mz"}:
        raise argparse.ArgumentTypeError(f"plane {text!r} must be two of fx, fy, mz, like fx,mz")
    return plane


def _cmd_sweep(args) -> int:
    from .graphs.sweep import sweep

    if args.grasp.dim != 2:
        raise ValueError(
            f"{args.grasp.name} is spatial; sweep planar grasps, or draw it with graspgym figures"
        )
    s = sweep(
        args.grasp,
        args.objective,
        step_deg=args.step_deg,
        magnitude=args.magnitude,
        moment=args.moment,
        plane=args.plane,
        fingers=args.fingers,
    )
    if args.out:
        s.to_csv(args.out)
        print(f"wrote {len(s.theta_deg)} directions to {args.out}")
    else:
        import csv

        from .graphs.sweep import csv_header

        writer = csv.writer(sys.stdout)
        writer.writerow(csv_header(args.grasp.n))
        writer.writerows(s.rows())
    if args.arcs:
        print(s.describe_arcs(), file=sys.stderr)
    return 0


def _cmd_figures(args) -> int:
    from .graphs.plots import figure_sphere, save, save_all
    from .graphs.sweep import sphere_sweep, sweep

    if args.grasp.dim == 3:
        given = [f"--{k}" for k, default in PLANAR_ONLY.items() if getattr(args, k) != default]
        if given:
            raise ValueError(f"{', '.join(given)} sweep planar grasps; {args.grasp.name} is spatial")
        step = SPHERE_STEP if args.step_deg is None else args.step_deg
        for o in args.objective:
            ss = sphere_sweep(args.grasp, o, step_deg=step)
            print(save(figure_sphere(ss), f"{args.out}/{args.grasp.name}_{o}_sphere.png"))
        return 0
    step = PLANAR_STEP if args.step_deg is None else args.step_deg
    sweeps = [
        sweep(args.grasp, o, step_deg=step, moment=args.moment, plane=args.plane, fingers=args.fingers)
        for o in args.objective
    ]
    prefix = "" if args.plane == ("fx", "fy") else f"{args.plane[0]}_{args.plane[1]}_"
    for path in save_all(sweeps, args.out, prefix=prefix, csv=True):
        print(path)
    return 0


def _cmd_quality(args) -> int:
    from . import quality as q

    g = args.grasp
    print(f"grasp {g.name}: {g.n} contacts")
    print(f"  min singular value of G : {q.min_singular_value(g):.4f}")
    print(f"  volume (prod sing. val.): {q.grasp_volume(g):.4f}")
    print(f"  Ferrari-Canny epsilon   : {q.ferrari_canny(g):.4f}")
    print(f"  force closure           : {q.force_closure(g)}")
    return 0


def _cmd_compare(args) -> int:
    from . import quality as q
    from .graphs.plots import figure_grasps, save
    from .graphs.sweep import sweep

    spatial = [g.name for g in args.grasp if g.dim != 2]
    if spatial:
        raise ValueError(f"compare overlays planar grasps; {', '.join(spatial)} is spatial")
    sweeps = [sweep(g, args.objective, step_deg=args.step_deg, moment=args.moment) for g in args.grasp]
    lines = [
        "| grasp | fingers | min singular value | volume | Ferrari-Canny epsilon | force closure "
        "| mean ||f_n|| | max ||f_n|| | directions resisted |",
        "|---" * 9 + "|",
    ]
    for s in sweeps:
        g, ok = s.grasp, np.isfinite(s.objective)
        mean, worst = (s.norm[ok].mean(), s.norm[ok].max()) if ok.any() else (np.nan, np.nan)
        lines.append(
            f"| {g.name} | {g.n} | {q.min_singular_value(g):.4f} | {q.grasp_volume(g):.4f} | "
            f"{q.ferrari_canny(g):.4f} | {q.force_closure(g)} | {mean:.4f} | {worst:.4f} | {ok.mean():.0%} |"
        )
    table = "\n".join(lines)
    print(table)
    if args.out:
        from pathlib import Path

        out = Path(args.out)
        print(save(figure_grasps(sweeps), out / f"compare_{args.objective}.png"))
        (out / f"compare_{args.objective}.md").write_text(table + "\n")
    return 0


def _cmd_motion(args) -> int:
    from .envs.motion_check import check_motion

    given = {k: v for k, v in (("eps", args.eps), ("duration", args.duration)) if v is not None}
    checks = [check_motion(args.grasp, o, fingers=args.fingers, **given) for o in args.objective]
    for c in checks:
        print(c.table() + "\n")
    print("agreement per criterion: " + ", ".join(f"{c.criterion} {100 * c.agreement:.0f}%" for c in checks))
    if args.json:
        from pathlib import Path

        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps([c.as_dict() for c in checks], indent=2))
        print(f"wrote {path}")
    if args.out:
        from .graphs.plots import figure_motion, save

        for c in checks:
            print(
                save(
                    figure_motion(c, args.grasp), f"{args.out}/motion_{c.grasp}_{c.criterion}_{c.fingers}.png"
                )
            )
    return 0


def _cmd_bench(args) -> int:
    from .graphs.bench import main as bench_main

    return bench_main(calls=args.calls, json_out=args.json)


def _add_fingers(parser) -> None:
    parser.add_argument(
        "--fingers",
        choices=FINGER_MODELS,
        default="force",
        help="finger model of the motion arcs (held: the paper's)",
    )


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="graspgym", description="Grasp-quality graphs of optimal finger forces.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    grasp_help = f"preset grasp ({', '.join(presets.names())})"

    s = sub.add_parser("solve", help="optimal forces for one wrench")
    s.add_argument("--grasp", type=_grasp, default="paper", help=grasp_help)
    s.add_argument("--objective", type=_objective, default="norm", help="norm, minimax or entropy")
    s.add_argument("--wrench", type=_wrench, required=True, help="external wrench fx,fy,mz (planar)")
    s.add_argument("--f-ref", type=_number, default=1.0, help="entropy reference force")
    s.add_argument("--json", action="store_true", help="print the solution as JSON")
    s.set_defaults(func=_cmd_solve)

    s = sub.add_parser("sweep", help="sweep the disturbance direction, write CSV")
    s.add_argument("--grasp", type=_grasp, default="paper", help=grasp_help)
    s.add_argument("--objective", type=_objective, default="norm", help="norm, minimax or entropy")
    s.add_argument("--step-deg", type=_number, default=1.0, help="angular step in degrees")
    s.add_argument("--magnitude", type=_number, default=1.0, help="disturbance force magnitude")
    s.add_argument("--moment", type=_number, default=0.0, help="constant disturbance moment")
    s.add_argument(
        "--plane", type=_plane, default=("fx", "fy"), help="wrench plane swept, e.g. fx,mz (torques)"
    )
    s.add_argument("--out", help="CSV path (default: standard output)")
    s.add_argument("--arcs", action="store_true", help="also print the motion arcs to standard error")
    _add_fingers(s)
    s.set_defaults(func=_cmd_sweep)

    s = sub.add_parser("figures", help="the paper's graphs as PNG")
    s.add_argument("--grasp", type=_grasp, default="paper", help=grasp_help)
    s.add_argument("--objective", type=_objective, nargs="+", default=list(OBJECTIVES))
    s.add_argument(
        "--step-deg",
        type=_number,
        default=None,
        help=f"angular step in degrees (default {PLANAR_STEP:g}; {SPHERE_STEP:g} on a spatial sphere)",
    )
    s.add_argument("--moment", type=_number, default=0.0)
    s.add_argument(
        "--plane", type=_plane, default=("fx", "fy"), help="wrench plane swept, e.g. fx,mz (torques)"
    )
    _add_fingers(s)
    s.add_argument("--out", required=True, help="output directory")
    s.set_defaults(func=_cmd_figures)

    s = sub.add_parser("quality", help="classic scalar quality measures")
    s.add_argument("--grasp", type=_grasp, default="paper", help=grasp_help)
    s.set_defaults(func=_cmd_quality)

    s = sub.add_parser("compare", help="several grasps of one object: graphs overlaid, scalar measures")
    s.add_argument("--grasp", type=_grasp, action="append", required=True, help=grasp_help + "; repeat")
    s.add_argument("--objective", type=_objective, default="norm", help="norm, minimax or entropy")
    s.add_argument("--step-deg", type=_number, default=1.0)
    s.add_argument("--moment", type=_number, default=0.0)
    s.add_argument("--out", help="output directory for compare_<objective>.png and .md")
    s.set_defaults(func=_cmd_compare)

    s = sub.add_parser("motion", help="each arc's impending motion checked in the world")
    s.add_argument("--grasp", type=_grasp, default="paper", help=grasp_help)
    s.add_argument("--objective", type=_objective, nargs="+", default=list(OBJECTIVES))
    _add_fingers(s)
    s.add_argument("--eps", type=_number, help="world friction is (1 - eps) x design (default 0.05)")
    s.add_argument("--duration", type=_number, help="seconds after which the twist is measured (default 0.1)")
    s.add_argument("--json", help="write the checks as JSON to this file")
    s.add_argument("--out", help="directory for motion_<grasp>_<objective>_<fingers>.png")
    s.set_defaults(func=_cmd_motion)

    s = sub.add_parser("bench", help="solver speed against the cvxpy path")
    s.add_argument("--calls", type=_count, default=2000, help="timed calls per criterion")
    s.add_argument("--json", help="also write the figures as JSON")
    s.set_defaults(func=_cmd_bench)

    for command in entry_points(group=COMMANDS_GROUP):  # commands of packages built on this one
        _add_plugin(sub, command)
    return p


def missing_requirements(extra: str) -> list[str]:
    """The distributions that graspgym's ``extra`` requires and that are not installed."""
    missing = []
    for requirement in requires("graspgym") or ():
        name, _, marker = requirement.partition(";")
        if f"extra == {extra!r}" in marker.replace('"', "'"):
            dist = re.match(r"[A-Za-z0-9._-]+", name.strip()).group()
            try:
                distribution(dist)
            except PackageNotFoundError:
                missing.append(dist)
    return missing


def _add_plugin(sub, command) -> None:
    """Add an entry point's command. graspgym's own (the ``agents`` package's
    demo) need the ``rl`` extra; without it the command says which to install."""
    missing = missing_requirements("rl") if command.dist and command.dist.name == "graspgym" else []
    if not missing:
        command.load()(sub)
        return
    message = f"needs {', '.join(missing)}, which the core install leaves out: {RL_INSTALL}"

    def refuse(_args) -> int:
        print(f"graspgym {command.name}: error: {message}", file=sys.stderr)
        return 2

    s = sub.add_parser(command.name, help=f"(needs {RL_INSTALL})", add_help=False)
    s.set_defaults(func=refuse, takes_any_arguments=True)


def _joined(argv: list[str]) -> list[str]:
    """``argv`` with ``--opt -1,2`` written ``--opt=-1,2``: argparse reads a value that
    starts with ``-`` as an option unless it is one plain number."""
    out, i = [], 0
    while i < len(argv):
        token = argv[i]
        value = argv[i + 1] if i + 1 < len(argv) else ""
        if token.startswith("--") and "=" not in token and NEGATIVE_LIST.match(value):
            out.append(f"{token}={argv[i + 1]}")
            i += 2
        else:
            out.append(token)
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(_joined(sys.argv[1:] if argv is None else list(argv)))
    if unknown and not getattr(args, "takes_any_arguments", False):
        parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:  # bad input found past parsing (e.g. a wrench of the wrong size)
        print(f"graspgym {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output path that cannot be written (a file where a folder goes)
        print(f"graspgym {args.command}: error: cannot write {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
