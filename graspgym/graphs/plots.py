"""The paper's graphs (matplotlib, imported lazily, drawn off-screen).

For a sweep of one criterion: the normal force of every finger, the
objective value with the force norm, and the normalized friction coefficient
of every contact against the disturbance direction, with the arcs of equal
limit pattern shaded by the impending motion of the sweep's finger model
(one colour per motion label) and labelled with it and the pattern. A
comparison figure overlays the three criteria; an ``overlay`` (a policy's
settled forces, for example) is drawn as markers over the optimal curves.
A motion figure sets predicted against measured initial twists arc by arc
(:mod:`graspgym.envs.motion_check`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..quality import contact_names, reach
from .sweep import Sweep

__all__ = [
    "Overlay",
    "figure_forces",
    "figure_objective",
    "figure_friction",
    "figure_criteria",
    "figure_grasps",
    "figure_sphere",
    "figure_motion",
    "save_all",
]

_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]
_ARC_COLORS = ["#fde0dd", "#e0ecf4", "#e5f5e0", "#fff7bc", "#efedf5", "#fee6ce", "#deebf7", "#f0f0f0"]
_CRITERION_STYLE = {"norm": "-", "minimax": "--", "entropy": ":"}


@dataclass(frozen=True)
class Overlay:
    """Points drawn over a sweep: ``theta_deg`` (M,), ``normal`` (M, n),
    ``objective`` (M,), ``mu_ratio`` (M, n), and a legend ``label``."""

    theta_deg: np.ndarray
    normal: np.ndarray
    objective: np.ndarray
    mu_ratio: np.ndarray
    label: str = "policy"


def _pyplot():
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("graspgym's plots need matplotlib: pip install matplotlib") from exc
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _theta_axis(ax, plane=("fx", "fy")):
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    where = "" if tuple(plane) == ("fx", "fy") else f" in the ({plane[0]}, {plane[1]}) plane"
    ax.set_xlabel(f"disturbance direction θ{where} [deg]")
    ax.grid(alpha=0.3)


def _shade_arcs(ax, sweep: Sweep, label: bool = True, min_width: float = 12.0):
    colors = {}
    for arc in sweep.arcs():
        key = arc["pattern"]
        color = colors.setdefault(arc["motion"], _ARC_COLORS[len(colors) % len(_ARC_COLORS)])
        for a, b in ((arc["start"], arc["end"]), (arc["start"] + 360, arc["end"] + 360)):
            lo, hi = max(a, 0.0), min(b, 360.0)
            if hi > lo:
                ax.axvspan(lo, hi, color=color, alpha=0.8, lw=0, zorder=0)
                if label and hi - lo >= min_width:
                    text = arc["motion"] + "\n" + key.replace("separate", "sep").replace("/", " ")
                    ax.text(
                        (lo + hi) / 2,
                        0.98,
                        text,
                        transform=ax.get_xaxis_transform(),
                        ha="center",
                        va="top",
                        fontsize=6.5,
                        rotation=90,
                        color="#333333",
                        zorder=5,
                    )
        ax.axvline(max(arc["start"], 0.0), color="#999999", lw=0.5, zorder=1)


def _markers(ax, x, y, color, label):
    """Overlay points (a policy's settled values) as open circles."""
    ax.plot(x, y, "o", ms=3.5, mfc="none", color=color, label=label)


def _per_contact(ax, sweep: Sweep, field: str, overlay, label):
    """One curve per contact of ``sweep.<field>`` (and the overlay's markers)."""
    for i, name in enumerate(contact_names(sweep.grasp.n)):
        color = _COLORS[i % len(_COLORS)]
        ax.plot(sweep.theta_deg, getattr(sweep, field)[:, i], color=color, lw=1.8, label=label(i, name))
        if overlay is not None:
            _markers(
                ax,
                overlay.theta_deg,
                getattr(overlay, field)[:, i],
                color,
                f"{overlay.label}, {label(i, name)}",
            )


def _title(sweep: Sweep, what: str) -> str:
    return f"{sweep.grasp.name}: {what} — {sweep.criterion} criterion"


def figure_forces(sweep: Sweep, overlay: Overlay | None = None):
    """Optimal normal force of every finger against θ."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.2))
    _shade_arcs(ax, sweep, label=False)
    _per_contact(ax, sweep, "normal", overlay, lambda i, name: f"finger {i + 1} ({name})")
    _theta_axis(ax, sweep.plane)
    ax.set_ylabel("normal force f_n [N per N of disturbance]")
    ax.set_ylim(bottom=0)
    ax.set_title(_title(sweep, "optimal normal forces"))
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    fig.tight_layout()
    return fig


def figure_objective(sweep: Sweep, overlay: Overlay | None = None):
    """Objective value and ``||f_n||`` against θ."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.2))
    _shade_arcs(ax, sweep, label=False)
    ax.plot(sweep.theta_deg, sweep.objective, color="#222222", lw=1.8, label=f"objective ({sweep.criterion})")
    ax.plot(sweep.theta_deg, sweep.norm, color="#1f77b4", lw=1.2, ls="--", label="force norm ||f_n||₂")
    if overlay is not None:
        _markers(ax, overlay.theta_deg, overlay.objective, "#222222", f"{overlay.label} objective")
    _theta_axis(ax, sweep.plane)
    ax.set_ylabel("value [N, or nats for entropy]")
    ax.set_ylim(bottom=0)
    ax.set_title(_title(sweep, "objective and force norm"))
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def figure_friction(sweep: Sweep, overlay: Overlay | None = None):
    """Normalized friction coefficient of every contact, arcs labelled."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.8))
    _shade_arcs(ax, sweep, label=True)
    _per_contact(ax, sweep, "mu_ratio", overlay, lambda i, name: f"contact {name}")
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    _theta_axis(ax, sweep.plane)
    ax.set_ylim(0, 1.9)
    ax.set_yticks(np.arange(0, 1.01, 0.25))
    ax.set_ylabel("normalized friction μ_i / μ_s  (gap: f_n = 0)")
    ax.set_title(_title(sweep, f"normalized friction and impending motion ({sweep.fingers} fingers)"))
    ax.legend(fontsize=7, ncol=3, loc="lower left")
    fig.tight_layout()
    return fig


def figure_criteria(sweeps: list[Sweep]):
    """The criteria side by side: every finger's force, the norm, and the
    largest friction ratio."""
    if not sweeps:
        raise ValueError("figure_criteria needs at least one sweep")
    plt = _pyplot()
    n = sweeps[0].grasp.n
    fig, axes = plt.subplots(n + 2, 1, figsize=(9, 2.1 * (n + 2)), sharex=True)
    names = contact_names(n)
    for s in sweeps:
        ls = _CRITERION_STYLE.get(s.criterion, "-")
        for i in range(n):
            axes[i].plot(s.theta_deg, s.normal[:, i], ls=ls, lw=1.6, label=s.criterion)
        axes[n].plot(s.theta_deg, s.norm, ls=ls, lw=1.6, label=s.criterion)
        with np.errstate(all="ignore"):
            worst = np.nanmax(np.where(np.isnan(s.mu_ratio), -np.inf, s.mu_ratio), axis=1)
        axes[n + 1].plot(
            s.theta_deg, np.where(np.isfinite(worst), worst, np.nan), ls=ls, lw=1.6, label=s.criterion
        )
    for i in range(n):
        axes[i].set_ylabel(f"f_n finger {i + 1} ({names[i]}) [N]", fontsize=8)
    axes[n].set_ylabel("||f_n||₂ [N]", fontsize=8)
    axes[n + 1].set_ylabel("max μ_i/μ_s", fontsize=8)
    axes[n + 1].set_ylim(0, 1.05)
    for ax in axes:
        _theta_axis(ax, sweeps[0].plane)
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes[:-1]:
        ax.set_xlabel("")
    names = ", ".join(s.criterion for s in sweeps)
    axes[0].set_title(f"{sweeps[0].grasp.name}: {names} compared (unit force disturbance)")
    fig.tight_layout()
    return fig


def _worst_ratio(s: Sweep) -> np.ndarray:
    with np.errstate(all="ignore"):
        worst = np.nanmax(np.where(np.isnan(s.mu_ratio), -np.inf, s.mu_ratio), axis=1)
    return np.where(np.isfinite(worst), worst, np.nan)


def figure_grasps(sweeps: list[Sweep]):
    """Several grasps of one object, one criterion: force norm, largest
    finger force, objective and largest friction ratio against θ."""
    plt = _pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    panels = (
        ("||f_n||₂ [N]", lambda s: s.norm),
        ("max_i f_n,i [N]", lambda s: s.normal.max(axis=1)),
        (f"objective ({sweeps[0].criterion})", lambda s: s.objective),
        ("max μ_i/μ_s", _worst_ratio),
    )
    for k, s in enumerate(sweeps):
        color = _COLORS[k % len(_COLORS)]
        for ax, (_, value) in zip(axes, panels):
            y = np.where(np.isfinite(s.objective), value(s), np.nan)
            ax.plot(s.theta_deg, y, color=color, lw=1.6, label=f"{s.grasp.name} ({s.grasp.n} fingers)")
    for ax, (label, _) in zip(axes, panels):
        ax.set_ylabel(label, fontsize=8)
        _theta_axis(ax, sweeps[0].plane)
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes[:-1]:
        ax.set_xlabel("")
    axes[3].set_ylim(0, 1.05)
    axes[0].set_title(f"grasps compared — {sweeps[0].criterion} criterion (gaps: disturbance not resisted)")
    fig.tight_layout()
    return fig


def figure_sphere(ss):
    """Heat maps over (azimuth, elevation) of the force direction: every
    finger's normal force, the objective, the largest friction ratio, and the
    regions of equal limit pattern (the spatial motion arcs)."""
    plt = _pyplot()
    n = ss.grasp.n
    panels = [
        (f"f_n finger {i + 1} ({name}) [N]", ss.normal[:, :, i]) for i, name in enumerate(contact_names(n))
    ]
    panels += [
        (f"objective ({ss.criterion})", ss.objective),
        ("max μ_i/μ_s", np.minimum(ss.max_mu_ratio, 1.0)),
    ]
    cols = 3
    rows = -(-(len(panels) + 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.9 * rows), squeeze=False)
    extent = (0, 360, -90, 90)
    for ax, (title, data) in zip(axes.flat, panels):
        limits = {"vmin": 0.0, "vmax": 1.0} if title.startswith("max") else {}
        im = ax.imshow(
            np.where(np.isfinite(data), data, np.nan),
            origin="lower",
            extent=extent,
            aspect="auto",
            cmap="viridis",
            interpolation="nearest",
            **limits,
        )
        fig.colorbar(im, ax=ax, fraction=0.046)
        ax.set_title(title, fontsize=9)
    pats = ss.patterns
    names, codes = np.unique(pats.astype(str), return_inverse=True)
    ax = axes.flat[len(panels)]
    ax.imshow(
        codes.reshape(pats.shape),
        origin="lower",
        extent=extent,
        aspect="auto",
        cmap="tab20",
        interpolation="nearest",
        vmin=0,
        vmax=19,
    )
    counts = np.bincount(codes.ravel(), minlength=len(names))
    top = np.argsort(counts)[::-1][:6]
    cmap = plt.get_cmap("tab20")
    handles = [plt.Rectangle((0, 0), 1, 1, color=cmap(k / 19)) for k in top]
    ax.legend(
        handles,
        [names[k].replace("separate", "sep") for k in top],
        fontsize=5.5,
        loc="lower left",
        framealpha=0.8,
    )
    ax.set_title("limit pattern regions (largest six)", fontsize=9)
    for a in axes.flat[len(panels) + 1 :]:
        a.axis("off")
    for a in axes.flat[: len(panels) + 1]:
        a.set_xticks(np.arange(0, 361, 90))
        a.set_yticks(np.arange(-90, 91, 45))
        a.set_xlabel("azimuth [deg]", fontsize=8)
        a.set_ylabel("elevation [deg]", fontsize=8)
    fig.suptitle(f"{ss.grasp.name}: unit force over the sphere — {ss.criterion} criterion")
    fig.tight_layout()
    return fig


def figure_motion(check, grasp):
    """Predicted against measured initial twists, arc by arc (``check`` a
    :class:`graspgym.envs.motion_check.MotionCheck` of ``grasp``). Left: the
    object with each arc's instantaneous centre, predicted (x) and measured
    (o); a centre beyond three reaches is drawn as the direction of the
    centre's velocity instead (predicted solid, measured dashed). Right: the
    angle between the twists against the disturbance direction, with the
    tolerance; static predictions sit at 0 (filled: the world held)."""
    plt = _pyplot()
    tol_deg = check.tol_deg
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5.2), gridspec_kw={"width_ratios": [1, 1.4]})
    c0 = grasp.center
    L = reach(grasp)
    if grasp.outline is not None:
        V = np.vstack([grasp.outline, grasp.outline[:1]])
        ax.plot(V[:, 0], V[:, 1], color="#444444", lw=1.5)
    for name, c in zip(contact_names(grasp.n), grasp.contacts):
        ax.plot(*c.position, "ks", ms=5)
        ax.annotate(name, c.position, xytext=(4, 4), textcoords="offset points", fontsize=9)
    window = 3.0 * L

    def draw(twist, color, marker, ls):
        vx, vy, om = twist
        if abs(om) > 1e-12 and np.hypot(vy / om, vx / om) <= window:
            ax.plot(c0[0] - vy / om, c0[1] + vx / om, marker, color=color, ms=8, mfc="none", mew=1.8)
        elif np.hypot(vx, vy) > 0:
            d = np.array([vx, vy]) / np.hypot(vx, vy) * 0.8 * L
            ax.annotate("", c0 + d, c0, arrowprops={"arrowstyle": "->", "color": color, "ls": ls, "lw": 1.6})

    for k, a in enumerate(check.arcs):
        color = _COLORS[k % len(_COLORS)]
        mid, half = a.mid, (a.end - a.start) / 2
        if a.predicted_twist is not None and any(a.predicted_twist):
            draw(a.predicted_twist, color, "x", "-")
            if a.measured != "static":
                draw(a.measured_twist, color, "o", "--")
            y = a.angle if np.isfinite(a.angle) else tol_deg * 1.5
            bx.errorbar(mid, y, xerr=half, fmt="o" if a.agree else "x", color=color, ms=6, capsize=3)
            if np.isfinite(a.control):
                bx.plot(mid, a.control, "_", color=color, ms=12, mew=2)
        else:
            bx.errorbar(
                mid, 0.0, xerr=half, fmt="s", color=color, ms=6, capsize=3, mfc=color if a.agree else "none"
            )
    ax.set_aspect("equal")
    ax.set_xlim(c0[0] - window, c0[0] + window)
    ax.set_ylim(c0[1] - window, c0[1] + window)
    ax.grid(alpha=0.3)
    ax.set_title("instantaneous centres: x predicted, o measured", fontsize=9)
    bx.axhline(tol_deg, color="k", ls=":", lw=1)
    bx.set_xlim(-45, 360)
    bx.set_xticks(np.arange(-45, 361, 45))
    bx.set_xlabel("disturbance direction θ of the arc [deg] (bar: the arc)")
    bx.set_ylabel("angle between predicted and measured twist [deg]")
    bx.set_ylim(bottom=-2)
    bx.grid(alpha=0.3)
    bx.set_title("o agrees, x not; dash: minus the control run; squares: static (filled: held)", fontsize=9)
    n = sum(a.agree for a in check.arcs)
    fig.suptitle(
        f"{check.grasp}, {check.criterion} criterion, {check.fingers} fingers: {n}/{len(check.arcs)} arcs "
        f"agree (world friction {1 - check.eps:.2f} x design, twist after {check.duration:g} s)"
    )
    fig.tight_layout()
    return fig


def save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    _pyplot().close(fig)
    return path


def save_all(sweeps: list[Sweep], out_dir, prefix: str = "", csv: bool = False) -> list[Path]:
    """Write ``{prefix}{criterion}_forces/objective/friction.png`` per sweep
    (with ``csv``, its ``{prefix}{criterion}_sweep.csv`` too) and
    ``{prefix}criteria.png``; return the figures' paths."""
    out = Path(out_dir)
    paths = []
    for s in sweeps:
        if csv:
            s.to_csv(out / f"{prefix}{s.criterion}_sweep.csv")
        for name, make in (
            ("forces", figure_forces),
            ("objective", figure_objective),
            ("friction", figure_friction),
        ):
            paths.append(save(make(s), out / f"{prefix}{s.criterion}_{name}.png"))
    if len(sweeps) > 1:
        paths.append(save(figure_criteria(sweeps), out / f"{prefix}criteria.png"))
    return paths
