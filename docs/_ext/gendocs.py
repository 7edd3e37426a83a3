"""The pages written at build time from the code, the tests and the results.

Sphinx runs :func:`generate` when the builder starts (``setup`` below), so a
page can never drift from what it describes:

* ``envs/<id>.md``: one page per registered env id, from the docstring of the
  class its registration names (or of that class's module, when the class
  docstring does not describe the observation), its registered arguments,
  its spaces as ``gym.make`` builds them, a frame rendered with
  ``render_mode="rgb_array"`` and its version history from ``CHANGELOG.md``;
* ``api/<group>.md``: autodoc of every module's public names (``__all__``, or
  the names a module defines without a leading underscore), each documented
  where it is defined;
* every docstring autodoc reads passes :func:`clean_docstring`, so a
  docstring the strict build cannot parse is shown verbatim instead of failing it;
* ``_generated/``: the benchmark headline table
  (``experiments/results/benchmark/headline.md``, which ``experiments/benchmark.py``
  writes from its ``summary.json``), the RLlib throughput table
  from ``bench_rllib.json``, the gallery of every figure under
  ``experiments/results/``, and the list of tests read from ``tests/``.

``python docs/_ext/gendocs.py --readme`` writes the headline table into
README.md between its markers; the docs build warns (an error under ``-W``)
when README's table is not ``headline.md``.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import io
import json
import pkgutil
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "experiments" / "results"
HEADLINE = RESULTS / "benchmark" / "headline.md"  # experiments/benchmark.py writes it from summary.json
README_BEGIN, README_END = "<!-- results:begin -->", "<!-- results:end -->"
FRAME_STEPS = 25  # control steps at the solver's optimal forces before the frame is drawn
# docstring paragraphs that open with one of these words start a section of an env page
ENV_SECTIONS = {
    "action": "Action space",
    "actions": "Action space",
    "observation": "Observation space",
    "observations": "Observation space",
    "reward": "Reward",
    "rewards": "Reward",
    "starting": "Starting state",
    "termination": "Termination and truncation",
    "truncation": "Termination and truncation",
    "episode": "Termination and truncation",
    "info": "Info",
    "arguments": "Arguments",
}
RST_UNDERLINE = re.compile(r"^([=\-~^\"'`#*+])\1{2,}\s*$")
RST_ROLE = re.compile(r":[\w:+-]+:(?=`)")
RST_INTERPRETED = re.compile(r"(?<![`\w])`[^`]+`(?!`)_{0,2}")


def write(path: Path, text: str) -> None:
    """Write ``text`` unless the file already holds it (keeps incremental builds incremental)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def fence(body: str, info: str) -> str:
    """A MyST code fence around ``body``, longer than any backtick run inside it."""
    ticks = "`" * max(3, max((len(m) for m in re.findall(r"`+", body)), default=0) + 1)
    return f"{ticks}{info}\n{body.rstrip()}\n{ticks}\n"


def rst(body: str, module: str | None = None, check: bool = True) -> str:
    """``body`` (reStructuredText) as an ``eval-rst`` block, roles resolved in
    ``module``; with ``check``, as plain text when docutils cannot read it (a
    docstring; directives that only Sphinx knows are written with ``check=False``)."""
    if check and not parses(body):
        return fence(body, "text")
    head = f".. currentmodule:: {module}\n\n" if module else ""
    return fence(head + body, "{eval-rst}")


def parses(text: str) -> bool:
    """Whether docutils reads ``text`` without a warning (roles and cross-references
    stand in as plain words: Sphinx resolves them, and not in a scratch document)."""
    from docutils.core import publish_doctree
    from docutils.utils import SystemMessage

    stream = io.StringIO()
    settings = {"report_level": 2, "halt_level": 5, "warning_stream": stream, "file_insertion_enabled": False}
    try:
        publish_doctree(RST_INTERPRETED.sub("x", RST_ROLE.sub("", text)), settings_overrides=settings)
    except (SystemMessage, AttributeError):  # AttributeError: a directive that needs Sphinx's state
        return False
    return not stream.getvalue()


def is_title(lines: list[str], i: int) -> bool:
    """Whether ``lines[i]`` is a reStructuredText section title (underlined by the next line)."""
    title, nxt = lines[i].strip(), (lines[i + 1] if i + 1 < len(lines) else "").strip()
    return bool(title) and bool(RST_UNDERLINE.match(nxt)) and len(nxt) >= len(title)


def slug(env_id: str) -> str:
    return env_id.split("/")[-1]


# -- docstrings ------------------------------------------------------------------------


def rst_sections(doc: str) -> list[tuple[str | None, str]]:
    """``doc`` split at its reStructuredText section titles: ``(title, body)``
    pairs, the first titled None (the text before any title)."""
    lines = doc.splitlines()
    sections, title, start, i = [], None, 0, 0
    while i < len(lines):
        if is_title(lines, i):
            sections.append((title, "\n".join(lines[start:i])))
            title, start, i = lines[i].strip(), i + 2, i + 2
            continue
        i += 1
    sections.append((title, "\n".join(lines[start:])))
    return [(t, b.strip("\n")) for t, b in sections if t or b.strip()]


def paragraphs(body: str) -> list[str]:
    """Blocks of ``body`` separated by blank lines, an indented block kept with
    the paragraph it continues."""
    blocks: list[list[str]] = []
    blank = True
    for line in body.splitlines():
        if not line.strip():
            blank = True
            if blocks:
                blocks[-1].append(line)
            continue
        if blank and not line[0].isspace():
            blocks.append([])
        if not blocks:
            blocks.append([])
        blocks[-1].append(line)
        blank = False
    return ["\n".join(b).strip("\n") for b in blocks]


def labelled(body: str) -> list[tuple[str, str]]:
    """The paragraphs of ``body`` grouped under the env section their first
    word names (:data:`ENV_SECTIONS`); paragraphs before any label are the
    ``Description``."""
    groups: list[tuple[str, list[str]]] = [("Description", [])]
    for par in paragraphs(body):
        word = re.match(r"[A-Za-z]+", par)
        heading = ENV_SECTIONS.get(word.group(0).lower()) if word else None
        if heading and heading != groups[-1][0]:
            known = [g for g in groups if g[0] == heading]
            if known:
                known[0][1].append(par)
                continue
            groups.append((heading, []))
        groups[-1][1].append(par)
    return [(h, "\n\n".join(p)) for h, p in groups if p]


def is_markdown(doc: str) -> bool:
    return bool(re.search(r"^#{1,4} \S", doc, re.M))


def env_docstring(cls) -> tuple[str, str]:
    """The docstring that describes ``cls``'s MDP and the module whose names it cites."""
    doc = inspect.getdoc(cls) or ""
    if not re.search(r"^(#+ )?Observations?\b", doc, re.M | re.I):
        module = sys.modules[cls.__module__]
        doc = inspect.cleandoc(module.__doc__ or "") or doc
    return doc, cls.__module__


def variant_blocks(body: str) -> tuple[str, list[str]]:
    """A Variants section as its introduction and its bullets."""
    intro, bullets = [], []
    for par in paragraphs(body):
        if par.startswith(("* ", "- ")):
            bullets += re.split(r"\n(?=[*-] )", par)
        else:
            intro.append(par)
    return "\n\n".join(intro), bullets


def mentions(text: str, env_id: str) -> bool:
    """Whether ``text`` names ``env_id`` (``graspgym/X-v0`` or ``X-v0``; not ``XY-v0``)."""
    return re.search(id_pattern(env_id), text) is not None


# -- environment pages -------------------------------------------------------------------


def first_id(text: str, ids) -> str | None:
    """The env id that ``text`` names first (an entry about an env starts with its id)."""
    found = [(m.start(), i) for i in ids for m in [re.search(id_pattern(i), text)] if m]
    return min(found)[1] if found else None


def id_pattern(env_id: str) -> str:
    """A regular expression for ``env_id`` as a whole word."""
    return r"(?<![\w-])" + re.escape(slug(env_id)) + r"(?![\w-])"


def changelog_entries(env_id: str, ids) -> list[tuple[str, str]]:
    """``(release, entry)`` for every CHANGELOG.md bullet that starts with ``env_id``."""
    path = ROOT / "CHANGELOG.md"
    release, out = None, []
    for block in re.split(r"\n(?=#|- )", path.read_text() if path.exists() else ""):
        head = re.match(r"## \[([^\]]+)\](.*)", block)
        if head:
            release = (head.group(1) + head.group(2)).strip()
        elif block.startswith("- ") and release and first_id(block, ids) == env_id:
            out.append((release, " ".join(block[2:].split())))
    return out


def render_frame(env_id: str, path: Path) -> str:
    """Render ``env_id`` after ``reset(seed=0)`` and up to :data:`FRAME_STEPS`
    steps at the solver's optimal forces into ``path``; the caption says what it shows."""
    import gymnasium as gym
    from matplotlib.image import imsave

    env = gym.make(env_id, render_mode="rgb_array")
    steps = 0
    try:
        _, info = env.reset(seed=0)
        to_action = getattr(env.unwrapped, "force_to_action", None)
        while steps < FRAME_STEPS and to_action and "optimal_normal_forces" in info:
            _, _, terminated, truncated, info = env.step(to_action(info["optimal_normal_forces"]))
            steps += 1
            if terminated or truncated:
                break
        path.parent.mkdir(parents=True, exist_ok=True)
        imsave(path, env.render())
    finally:
        env.close()
    after = f", then {steps} steps at the solver's optimal forces" if steps else ""
    return f'`gym.make({env_id!r}, render_mode="rgb_array")` after `reset(seed=0)`{after}.'


def spaces(env_id: str):
    """The action and observation spaces ``gym.make(env_id)`` builds."""
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        return env.action_space, env.observation_space
    finally:
        env.close()


def argument_table(cls, registered: dict) -> list[str]:
    """Every constructor argument of ``cls`` with its default and the value ``registered`` gives it."""
    try:
        params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    except (TypeError, ValueError):
        return []
    rows = ["| argument | default | registered for this id |", "|---|---|---|"]
    for p in params:
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        default = "(required)" if p.default is p.empty else f"`{p.default!r}`"
        given = f"`{registered[p.name]!r}`" if p.name in registered else ""
        cells = (c.replace("|", "\\|").replace("\n", " ") for c in (default, given))
        rows.append(f"| `{p.name}` | " + " | ".join(cells) + " |")
    return rows if len(rows) > 2 else []


def env_page(src: Path, env_id: str, ids, cls) -> tuple[str, list, list[str]]:
    """The page of ``env_id``, its CHANGELOG.md entries, and its docstring's Variants sections."""
    import gymnasium as gym

    doc, module = env_docstring(cls)
    spec = gym.spec(env_id)
    action, observation = spaces(env_id)
    caption = render_frame(env_id, src / "envs" / "frames" / f"{slug(env_id)}.png")
    kwargs = ", ".join(f"{k}={v!r}" for k, v in spec.kwargs.items()) or "none"
    vector = getattr(spec, "vector_entry_point", None)
    out = [f"# {env_id}", "", f"```{{figure}} frames/{slug(env_id)}.png", ":width: 320px", "", caption, "```"]
    out += [
        "",
        "| | |",
        "|---|---|",
        f"| Action space | `{action}` |",
        f"| Observation space | `{observation}` |",
        f"| Time limit | {spec.max_episode_steps} steps |",
        f"| Registered arguments | `{kwargs}` |",
        f"| Entry point | `{spec.entry_point}` |",
    ]
    if vector:
        out.append(f"| Vector entry point | `{vector}` |")
    out += ["", "```python", "import gymnasium as gym", "import graspgym  # registers the ids", ""]
    out += [f"env = gym.make({env_id!r})", f"venv = gym.make_vec({env_id!r}, num_envs=8)", "```", ""]
    sections = [] if is_markdown(doc) else rst_sections(doc)
    variants = [b for t, b in sections if t and "variant" in t.lower()]
    for body in variants:
        intro, bullets = variant_blocks(body)
        own = [b for b in bullets if mentions(b, env_id)]
        if own:
            out += ["## This variant", "", rst(own[0] + "\n\n" + intro, module)]
    for title, body in sections:
        if title is None:
            for heading, text in labelled(body):
                out += [f"## {heading}", "", rst(text, module)]
        elif "variant" not in title.lower():
            out += [f"## {title}", "", rst(body, module)]
    if is_markdown(doc):
        out.append(markdown_body(doc))
        variants = [markdown_body(b) for t, b in markdown_sections(doc) if "variant" in t.lower()]
    else:
        variants = [rst(b, module) for b in variants]
    table = argument_table(cls, spec.kwargs)
    if table:
        note = f"`gym.make({env_id!r}, **kwargs)` overrides any of them."
        out += ["## Arguments and their defaults", "", note, ""] + table + [""]
    entries = changelog_entries(env_id, ids)
    out += ["## Version history", ""]
    out += [f"- **{release}**: {entry}" for release, entry in entries] or ["(no CHANGELOG.md entry)"]
    return "\n".join(out) + "\n", entries, variants


def markdown_sections(doc: str) -> list[tuple[str, str]]:
    """``(heading, body)`` of a Markdown docstring's sections, split at its highest heading level."""
    levels = [len(m) for m in re.findall(r"^(#{1,6}) ", doc, re.M)]
    if not levels:
        return []
    top = "#" * min(levels)
    parts = re.split(rf"^{top} (.+)$", doc, flags=re.M)
    return list(zip(parts[1::2], (b.strip("\n") for b in parts[2::2])))


def markdown_body(doc: str) -> str:
    """A Markdown docstring with its headings moved so the highest is ``##`` (the page's title is the id)."""
    levels = [len(m) for m in re.findall(r"^(#{1,6}) ", doc, re.M)]
    shift = 2 - min(levels, default=2)
    return re.sub(r"^(#{1,6}) ", lambda m: "#" * (len(m.group(1)) + shift) + " ", doc, flags=re.M) + "\n"


def entry_class(entry_point: str):
    module_name, _, name = entry_point.partition(":")
    return getattr(importlib.import_module(module_name), name)


def write_env_pages(src: Path, warn) -> None:
    """The env pages, and for the index: the table of ids, the Variants and the vector env's docstring."""
    import gymnasium as gym

    import graspgym

    ids = list(getattr(graspgym, "ENV_IDS", [i for i in gym.registry if i.startswith("graspgym/")]))
    table = ["| id | action | observation | registered arguments |", "|---|---|---|---|"]
    variants_text, vector = [], None
    for env_id in ids:
        spec = gym.spec(env_id)
        page, entries, variants = env_page(src, env_id, ids, entry_class(spec.entry_point))
        if not entries:
            warn(f"CHANGELOG.md has no entry that starts with {env_id}")
        write(src / "envs" / f"{slug(env_id)}.md", page)
        action, observation = spaces(env_id)
        kwargs = ", ".join(f"`{k}={v!r}`" for k, v in spec.kwargs.items())
        table.append(f"| [{env_id}]({slug(env_id)}.md) | {action.shape} | {observation.shape} | {kwargs} |")
        variants_text = variants_text or variants
        vector = vector or getattr(spec, "vector_entry_point", None)
    gen = src / "_generated"
    write(gen / "variants.md", (variants_text[0] if variants_text else "") + "\n")
    write(gen / "env_table.md", "\n".join(table) + "\n")
    if vector:
        cls = entry_class(vector)
        doc = inspect.getdoc(cls) or ""
        if len(doc.split()) < 60:  # a pointer to the module docstring, not the description
            doc = inspect.cleandoc(sys.modules[cls.__module__].__doc__ or "") or doc
        write(gen / "vector_env.md", (doc + "\n") if is_markdown(doc) else rst(doc, cls.__module__))


# -- API reference -----------------------------------------------------------------------


def defined_names(module) -> set[str]:
    """Names bound at module level by ``module``'s own source (not by an import)."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return set()
    names = set()
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            targets = [node.target]
        for target in targets:
            names |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
        if isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            names.add(node.name)
    return names


def public_names(module) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_") and n in defined_names(module)]
    return list(names)


def api_section(module) -> str:
    """The module's docstring, then every public name it defines, then the names it re-exports."""
    here, elsewhere = [], []
    own = defined_names(module)
    for name in public_names(module):
        obj = getattr(module, name, None)
        home = getattr(obj, "__module__", None) if callable(obj) else None
        if (home or (module.__name__ if name in own else None)) == module.__name__:
            if inspect.isclass(obj):
                here.append(f".. autoclass:: {module.__name__}.{name}\n   :members:\n")
            elif callable(obj):
                here.append(f".. autofunction:: {module.__name__}.{name}\n")
            else:
                here.append(f".. autodata:: {module.__name__}.{name}\n")
        else:
            origin = home or defining_module(name)
            elsewhere.append(f":py:obj:`~{origin}.{name}`" if origin else f"``{name}``")
    body = f".. automodule:: {module.__name__}\n\n" + "\n".join(here)
    if elsewhere:
        body += "\n.. rubric:: Also importable from here\n\n" + ", ".join(elsewhere) + "\n"
    return f"## `{module.__name__}`\n\n" + rst(body, check=False)


def defining_module(name: str) -> str | None:
    """The loaded graspgym or agents module whose own source binds the public ``name``."""
    for module_name, module in list(sys.modules.items()):
        if module_name.split(".")[0] in ("graspgym", "agents") and name in public_names(module):
            if name in defined_names(module):
                return module_name
    return None


def modules(package: str) -> list[tuple[str, object | Exception]]:
    """``(name, module or import error)`` of ``package`` and its public submodules."""
    out = []
    try:
        root = importlib.import_module(package)
    except Exception as exc:  # noqa: BLE001 - an optional dependency missing: say so on the page
        return [(package, exc)]
    out.append((package, root))
    for info in pkgutil.walk_packages(root.__path__, package + ".", onerror=lambda _: None):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        try:
            out.append((info.name, importlib.import_module(info.name)))
        except Exception as exc:  # noqa: BLE001
            out.append((info.name, exc))
    return out


API_GROUPS = {
    "graspgym": "The model: grasps, presets, criteria, quality, motion, the command line",
    "graspgym.forces": "The optimal-force solver",
    "graspgym.graphs": "Sweeps, the paper's graphs, the solver benchmark",
    "graspgym.envs": "The environments",
    "agents": "The application: expert, baselines, training, evaluation",
}


def group_of(module_name: str) -> str:
    """The longest :data:`API_GROUPS` key that ``module_name`` is or lies under."""
    return max((g for g in API_GROUPS if module_name == g or module_name.startswith(g + ".")), key=len)


def write_api_pages(src: Path) -> None:
    found = {name: mod for name, mod in modules("graspgym") + modules("agents")}
    for group, title in API_GROUPS.items():
        members = [name for name in found if group_of(name) == group]
        lines = [f"# `{group}`: {title.split(':')[0].lower()}", "", title + ".", ""]
        missing = [n for n in members if isinstance(found[n], Exception)]
        if missing:
            lines += [
                "Not importable in the environment that built these pages (install "
                "`graspgym[rl]` to document them): " + ", ".join(f"`{n}`" for n in missing) + ".",
                "",
            ]
        lines += [api_section(found[n]) for n in members if not isinstance(found[n], Exception)]
        write(src / "api" / f"{group}.md", "\n".join(lines))


# -- results, figures, tests -------------------------------------------------------------


def rllib_table(path: Path) -> str:
    data = json.loads(path.read_text())
    lines = [
        f"{data['env']}, {data['steps']} env steps per row, {data.get('cpus', '?')} CPUs.",
        "",
        "| env runners x envs each | env steps/s | reference steps/s | ratio |",
        "|---|---|---|---|",
    ]
    for r in data["rows"]:
        lines.append(
            f"| {r['env_runners']} x {r['envs_per_runner']} | {r['env_steps_per_s']:.0f} | "
            f"{r['reference_steps_per_s']:.0f} | {r['ratio']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def solver_bench_tables(path: Path) -> str:
    """``graspgym bench --json``'s tables: per-call times against cvxpy's, and the sweep."""
    data, out = json.loads(path.read_text()), []
    titles = {"planar": "The paper grasp (planar)", "spatial_cube_four": "`cube_four` (spatial, exact cones)"}
    for key, rows in data.items():
        if isinstance(rows, dict) and all(isinstance(r, dict) and "us_per_call" in r for r in rows.values()):
            out += [
                f"**{titles.get(key, key)}**",
                "",
                "| criterion | graspgym [µs/call] | cvxpy [µs/call] | speed-up | first call [ms] |",
                "|---|---|---|---|---|",
            ]
            out += [
                f"| {name} | {r['us_per_call']:.1f} | {r['cvxpy_us_per_call']:.0f} | "
                f"{r['speedup']:.0f}x | {r['first_call_ms']:.1f} |"
                for name, r in rows.items()
            ]
            out.append("")
    sweep = data.get("sweep_3600_all_criteria_s")
    if sweep:
        out.append(
            f"3600-direction sweep, all three criteria: {sweep['warm']:.3f} s "
            f"({sweep['cold']:.3f} s the first time, while learning the regions)."
        )
    new = data.get("new_grasp_per_call")
    if new:
        out += [
            "",
            "**A new grasp every call** (`RandomGrasp-v0` levels' grasps: a solver built and its first",
            "wrench solved, or under norm deferred (`graspgym.forces.deferred`: the solver built only",
            "where Clarabel answers), against cvxpy's path built and solved once per grasp)",
            "",
            "| criterion | graspgym [µs/grasp] | cvxpy [µs/grasp] | speed-up |",
            "|---|---|---|---|",
        ]
        out += [
            f"| {name} | {r['us_per_grasp']:.0f} | {r['cvxpy_us_per_grasp']:.0f} | {r['speedup']:.0f}x |"
            for name, r in new.items()
        ]
    return "\n".join(out) + "\n"


def policy_table(folder: Path) -> str:
    """The shipped policies from their ``.json`` sidecars (written by ``agents.train``)."""
    lines = [
        "| policy | env id | algorithm | warm start | env steps (clone + RL) | kept at | "
        "train time [s] | training evaluation: success / force norm [N] (episodes) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    commands = []
    for path in sorted(folder.rglob("*.json")):
        d = json.loads(path.read_text())
        if "algo" not in d and "method" not in d:
            continue
        name = path.relative_to(folder).with_suffix("").as_posix()  # --policy experiments/policies/<name>
        ev = d.get("eval") or d.get("held_out", {}).get("policy", {})
        c = d.get("config", {})  # experiments/train_random_grasp.py's: DAgger's labelled states
        dagger = c.get("expert_states", 0) + c.get("rounds", 0) * c.get("round_states", 0)
        cloned = d.get("bc_env_steps", dagger)
        steps = f"{cloned // 1000}k + {d.get('timesteps', 0) // 1000}k"
        lines.append(
            f"| `{name}` | {slug(d.get('env_id', '?'))} | {d.get('algo', 'mlp')} | "
            f"{d.get('warm_start', d.get('method', '?'))} | "
            f"{steps} | {d.get('best_step', 0) // 1000}k | {d.get('train_wall_time_s', 0):.0f} | "
            f"{ev.get('success_rate', float('nan')):.2f} / {ev.get('mean_force_norm', float('nan')):.2f} "
            f"({ev.get('episodes', '?')}) |"
        )
        if d.get("command"):
            commands.append(re.sub(r" --log-dir \S+", "", d["command"]))  # where logs went, not how
    out = "\n".join(lines) + "\n\nThe commands that trained them, as their sidecars record:\n\n"
    return out + fence("\n".join(commands), "bash")


def figure_gallery(src: Path) -> str:
    """Every PNG under experiments/results, one section per folder."""
    out = []
    folders: dict[Path, list[Path]] = {}
    for png in sorted(RESULTS.rglob("*.png")):
        folders.setdefault(png.parent, []).append(png)
    for folder, pngs in folders.items():
        out += [f"### `{folder.relative_to(ROOT).as_posix()}/`", ""]
        for png in pngs:
            rel = Path("..", png.relative_to(ROOT)).as_posix()  # from docs/results.md, which includes it
            out += [f"```{{figure}} {rel}", ":width: 45%", "", f"`{png.name}`", "```", ""]
    return "\n".join(out)


def experiment_list() -> str:
    """Every script in experiments/: its docstring's first line and the command it documents."""
    rows = ["| script | what it makes | command |", "|---|---|---|"]
    for path in sorted((ROOT / "experiments").glob("*.py")):
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        summary = " ".join(doc.split("\n\n")[0].split())
        command = next((ln for ln in doc.splitlines() if ln.strip().startswith("python ")), "")
        command = " ".join(command.split("  #")[0].split())  # without its comment
        summary, command = (c.replace("|", "\\|") for c in (summary, command))
        rows.append(f"| `{path.name}` | {summary} | " + (f"`{command}`" if command else "") + " |")
    return "\n".join(rows) + "\n"


def marks(node) -> set[str]:
    """The ``slow`` and ``wheel`` marks that ``node`` (a decorator list or an assignment) names."""
    return {n.attr for n in ast.walk(node) if isinstance(n, ast.Attribute) and n.attr in ("slow", "wheel")}


def test_list() -> str:
    """Every test module: its docstring's first paragraph and its tests' names as sentences."""
    out = []
    for path in sorted((ROOT / "tests").glob("test_*.py")):
        tree = ast.parse(path.read_text())
        doc = (ast.get_docstring(tree) or "").split("\n\n")[0]
        module_marks = set().union(
            *(marks(n) for n in tree.body if isinstance(n, ast.Assign) and "pytestmark" in ast.unparse(n))
        )
        tests = []
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                tags = module_marks.union(*(marks(d) for d in node.decorator_list))
                tag = f" *({', '.join(sorted(tags))})*" if tags else ""
                tests.append(f"- {node.name[5:].replace('_', ' ')}{tag}")
        out += [f"### `tests/{path.name}`", ""]
        if doc:
            out += [rst(doc, None), ""]
        out += tests + [""]
    return "\n".join(out)


def write_results(src: Path, warn) -> None:
    gen = src / "_generated"
    if HEADLINE.exists():
        table = HEADLINE.read_text()
        write(gen / "benchmark_headline.md", table)
        readme = (ROOT / "README.md").read_text()
        if README_BEGIN in readme and table.strip() not in readme:
            warn("README.md's results table is not headline.md: run python docs/_ext/gendocs.py --readme")
    else:
        write(gen / "benchmark_headline.md", "No benchmark run in `experiments/results/benchmark/` yet.\n")
    rllib = RESULTS / "bench_rllib.json"
    if rllib.exists():
        write(gen / "rllib.md", rllib_table(rllib))
    write(gen / "policies.md", policy_table(ROOT / "experiments" / "policies"))
    bench = RESULTS / "bench_solver.json"
    if bench.exists():
        write(gen / "bench_solver.md", solver_bench_tables(bench))
    write(gen / "figures.md", figure_gallery(src))
    write(gen / "tests.md", test_list())
    write(gen / "experiments.md", experiment_list())


# -- Sphinx ----------------------------------------------------------------------------


def clean_docstring(app, what, name, obj, options, lines) -> None:
    """Docstrings are written for readers of the source first; two things in
    them would stop a strict build. Section titles (autodoc nests a module
    docstring in a directive, where titles are not allowed) become rubrics,
    and a docstring that still does not parse is shown verbatim. A constant
    without a docstring of its own shows none, not its type's."""
    if what in ("data", "attribute") and "\n".join(lines).strip() == (inspect.getdoc(type(obj)) or ""):
        lines[:] = []
    out, i = [], 0
    while i < len(lines):
        if is_title(lines, i):
            out += [f".. rubric:: {lines[i].strip()}", ""]
            i += 2
            continue
        out.append(lines[i])
        i += 1
    lines[:] = out
    if "\n".join(lines).strip() and not parses("\n".join(lines)):
        from sphinx.util import logging

        logging.getLogger("gendocs").verbose("docstring of %s is not reStructuredText; shown verbatim", name)
        lines[:] = ["::", ""] + ["    " + line for line in lines] + [""]


def generate(app) -> None:
    from sphinx.util import logging

    logger = logging.getLogger("gendocs")
    src = Path(app.srcdir)
    write_env_pages(src, logger.warning)
    write_api_pages(src)
    write_results(src, logger.warning)


def setup(app):
    app.connect("builder-inited", generate)
    app.connect("autodoc-process-docstring", clean_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


def update_readme() -> int:
    """Write the headline table between README's markers."""
    path = ROOT / "README.md"
    text = path.read_text()
    begin, end = text.find(README_BEGIN), text.find(README_END)
    if begin < 0 or end < begin:
        print(f"README.md has no {README_BEGIN} ... {README_END} markers", file=sys.stderr)
        return 2
    table = HEADLINE.read_text()
    path.write_text(text[: begin + len(README_BEGIN)] + "\n" + table + text[end:])
    return 0


if __name__ == "__main__":
    if sys.argv[1:] != ["--readme"]:
        print("usage: python docs/_ext/gendocs.py --readme", file=sys.stderr)
        sys.exit(2)
    sys.exit(update_readme())
