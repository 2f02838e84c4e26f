"""The package's layering: imports between its subpackages point down only, the runtime never
imports ``training``, and no module imports another package's private names.

The allowed arrows are the ones each package's docstring states; this test keeps them true.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import imaginenav

ROOT = Path(imaginenav.__file__).resolve().parent

ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "mapping": {"core"},
    "world": {"core"},
    "vlm": {"core"},
    "where2imagine": {"core"},
    "envs": {"core", "world"},
    "proposers": {"core", "where2imagine"},
    "synthesizers": {"core"},
    # View sets are rendered in the world's houses; the evaluation warps imagined views.
    "perception": {"core", "world", "synthesizers"},
    "planners": {"core", "vlm", "perception"},
    "detectors": {"core", "vlm", "perception"},
    "controllers": {"core", "mapping"},
    # FBE approaches a seen target with the geometric controller; the shortest-path oracle agent
    # follows the built-in world's ground-truth grid.
    "agents": {"core", "mapping", "world", "controllers"},
    "runs": {"core", "world", "envs", "vlm"},
    "compose": {
        "core",
        "mapping",
        "world",
        "envs",
        "vlm",
        "where2imagine",
        "proposers",
        "synthesizers",
        "planners",
        "detectors",
        "perception",
        "controllers",
        "agents",
        "runs",
    },
    "training": {"core", "mapping", "world", "envs", "where2imagine", "proposers", "agents", "controllers", "compose"},
}
"""Package -> the packages it may import (besides itself). ``cli.py`` may import anything."""
ALLOWED["eval"] = ALLOWED["compose"] | {"compose"}  # eval runs whatever composition can build
ALLOWED["ros"] = ALLOWED["compose"] | {"compose"}  # the ROS nodes build the agent through composition; nothing imports them


def _package_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "imaginenav" or len(parts) < 2:
        return None
    return parts[1]


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """(module, imported names, line) for every ``import``/``from ... import`` in a file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = ".".join(("imaginenav", *path.relative_to(ROOT).with_suffix("").parts[:-1]))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((alias.name, [], node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            out.append((module, [a.name for a in node.names], node.lineno))
    return out


def _modules() -> list[Path]:
    return sorted(p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_package_is_in_the_table() -> None:
    packages = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert packages - set(ALLOWED) == set(), "a new package needs its row in ALLOWED (and its docstring)"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down(path: Path) -> None:
    rel = path.relative_to(ROOT)
    if len(rel.parts) == 1:  # cli.py, __init__.py: the top may import anything
        return
    own = rel.parts[0]
    bad = []
    for module, names, line in _imports(path):
        target = _package_of(module)
        if target is None or target == own:
            continue
        if target not in ALLOWED[own]:
            bad.append(f"line {line}: {own} imports {module}")
        private = [n for n in names if n.startswith("_")] + (
            [module] if any(p.startswith("_") and p != "__init__" for p in module.split(".")) else []
        )
        if private:
            bad.append(f"line {line}: private name(s) {private} of {module}")
    assert not bad, f"{rel}: " + "; ".join(bad)


def test_package_docstrings_say_what_they_may_import() -> None:
    missing = []
    for name in ALLOWED:
        init = ROOT / name / "__init__.py"
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) if init.exists() else None
        if not doc or "import" not in doc.lower():
            missing.append(name)
    assert not missing, f"packages whose docstring does not say what they may import: {missing}"


def test_nothing_but_the_command_line_imports_ros() -> None:
    """``ros`` is an optional extra (rclpy): only ``cli.py`` names it, and it imports rclpy lazily."""
    bad = [
        f"{path.relative_to(ROOT)}:{line}"
        for path in _modules()
        if path.relative_to(ROOT).parts[0] not in ("ros", "cli.py")
        for module, _, line in _imports(path)
        if _package_of(module) == "ros"
    ]
    assert not bad, f"modules importing imaginenav.ros: {bad}"
