"""Training stays apart from the runtime: the import graph, read from the sources (nothing is imported)."""

from __future__ import annotations

import ast
from pathlib import Path

import imaginenav

PACKAGE = Path(imaginenav.__file__).resolve().parent


def _imports(path: Path) -> set[str]:
    """Every ``imaginenav.*`` module a file imports, at the top or inside a function."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {n for n in names if n.startswith("imaginenav.")}


def _modules(folder: str = "") -> dict[str, set[str]]:
    return {str(p.relative_to(PACKAGE)): _imports(p) for p in sorted((PACKAGE / folder).rglob("*.py"))}


def test_nothing_in_the_runtime_imports_training():
    offenders = {
        name: sorted(i for i in imports if i.startswith("imaginenav.training"))
        for name, imports in _modules().items()
        if not name.startswith("training/") and name != "cli.py"
    }
    assert not {k: v for k, v in offenders.items() if v}


def test_where2imagine_runtime_imports_neither_proposers_nor_training():
    offenders = {
        name: sorted(i for i in imports if i.startswith(("imaginenav.proposers", "imaginenav.training")))
        for name, imports in _modules("where2imagine").items()
    }
    assert not {k: v for k, v in offenders.items() if v}


def test_the_where2imagine_proposer_needs_only_the_runtime():
    imports = _imports(PACKAGE / "proposers" / "where2imagine.py")
    assert not [i for i in imports if i.startswith("imaginenav.training")]
    assert {i for i in imports if i.startswith("imaginenav.where2imagine")} <= {
        "imaginenav.where2imagine.checkpoint",
        "imaginenav.where2imagine.model",
        *(
            f"imaginenav.where2imagine.checkpoint.{n}"
            for n in ("MissingCheckpointError", "checkpoint_paths", "check_checkpoint", "load_checkpoint")
        ),
        *(f"imaginenav.where2imagine.model.{n}" for n in ("resize_rgb", "inference_network")),
    }
