"""Print pip constraints pinning each direct dependency to its declared floor.

    python3 .ci/floors.py rl > floors.txt    # the core's and the rl extra's
    pip install -c floors.txt -e ".[rl]"
    python .ci/floors.py --check rl          # the installed versions are the floors
    python3 .ci/floors.py --requirements test   # the core's and the extras' requirements, as declared

Every ``name>=X`` of ``[project] dependencies`` and of the extras named on the
command line becomes ``name==X``. torch is the exception: it stays at 2.13.0,
the CPU build on disk (any other torch release downloads GBs of CUDA), so its
floor is not tested. Needs Python 3.11 (tomllib).
"""

import re
import sys
from pathlib import Path

import tomllib

PINNED = {"torch": "2.13.0"}


def floors(pyproject: Path, extras: list[str]) -> list[str]:
    project = tomllib.loads(pyproject.read_text())["project"]
    requirements = project["dependencies"] + [r for e in extras for r in project["optional-dependencies"][e]]
    pins = {}
    for requirement in requirements:
        match = re.fullmatch(r"([A-Za-z0-9._-]+)(\[[^]]*\])?\s*(.*)", requirement.split(";")[0].strip())
        name, spec = match.group(1), match.group(3)
        if name == project["name"]:  # an extra that includes another ("graspgym[rl]")
            continue
        low = re.search(r">=\s*([^,\s]+)", spec)
        if name in PINNED:
            pins[name] = PINNED[name]
        elif low:
            pins[name] = low.group(1)
    return [f"{name}=={version}" for name, version in pins.items()]


def requirements(pyproject: Path, extras: list[str]) -> list[str]:
    """The requirements of the core and of ``extras`` as declared, an extra that
    names the project (``graspgym[rl,data]``) replaced by those extras' own:
    what ``pip install ".[extras]"`` installs besides the project."""
    project = tomllib.loads(pyproject.read_text())["project"]
    out, todo, seen = list(project["dependencies"]), list(extras), set()
    while todo:
        extra = todo.pop(0)
        if extra in seen:
            continue
        seen.add(extra)
        for requirement in project["optional-dependencies"][extra]:
            match = re.fullmatch(r"([A-Za-z0-9._-]+)\[([^]]*)\](.*)", requirement.strip())
            if match and match.group(1) == project["name"]:
                todo += [e.strip() for e in match.group(2).split(",")]
            else:
                out.append(requirement)
    return out


def check(pins: list[str]) -> int:
    """Print the installed version of each pinned distribution; 1 if one is not its pin."""
    from importlib.metadata import version

    from packaging.version import Version

    wrong = 0
    for pin in pins:
        name, want = pin.split("==")
        have = version(name)
        ok = Version(have.split("+")[0]) == Version(want)  # torch's local build tag: 2.13.0+cpu
        wrong += not ok
        print(f"{name} {have}" + ("" if ok else f" (floor {want})"))
    return int(wrong > 0)


if __name__ == "__main__":
    args = sys.argv[1:]
    extras = [a for a in args if a not in ("--check", "--requirements")]
    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    if "--requirements" in args:
        print("\n".join(requirements(pyproject, extras)))
        sys.exit(0)
    pins = floors(pyproject, extras)
    if "--check" in args:
        sys.exit(check(pins))
    print("\n".join(pins))
