"""Write README.md's reliability section from the cases ``tests/test_reliability.py`` runs.

    .venv/bin/python scripts/reliability_table.py           # rewrite the section in README.md
    .venv/bin/python scripts/reliability_table.py --check   # exit 1 when README.md differs

The section sits between ``<!-- reliability:start -->`` and ``<!-- reliability:end -->``; its table
is made from ``CASES`` and ``MEASURED`` in the test module, which runs every case (and a test there
fails when README.md's section is not what this script writes), so the table cannot drift from
what the tests assert.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
START = "<!-- reliability:start -->"
END = "<!-- reliability:end -->"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def render_table(cases: Iterable[Any], measured: Iterable[Any] = (), placeholders: Mapping[str, str] | None = None) -> str:
    """The markdown of the section (without its markers): one row per case, then per measured
    fact, then what the placeholders of the commands stand for."""
    lines = [
        "Generated from `tests/test_reliability.py` by `scripts/reliability_table.py`; every row is a test.",
        "",
        "| Input | Command | Exit | The one line on stderr holds (or: what happens) |",
        "|---|---|---:|---|",
    ]
    for case in cases:
        expect = f"the traceback (no one line), ending in {case.expect}" if getattr(case, "traceback", False) else case.expect
        lines.append(f"| {_cell(case.input)} | `imaginenav {_cell(case.command)}` | {case.exit_code} | {_cell(expect)} |")
    for fact in measured:
        name = fact.test.rpartition("::")[2]
        lines.append(
            f"| {_cell(fact.input)} | `imaginenav {_cell(fact.command)}` | {fact.exit_code} | {_cell(fact.expect)} (`{name}`) |"
        )
    if placeholders:
        lines += ["", "In the commands: " + "; ".join(f"`{word}` {text}" for word, text in placeholders.items()) + "."]
    return "\n".join(lines)


def readme_section(text: str) -> str:
    """What README.md holds between the markers (stripped); a ValueError when they are missing."""
    start, end = text.find(START), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"README.md lacks the {START} ... {END} markers")
    return text[start + len(START) : end].strip()


def with_section(text: str, section: str) -> str:
    """``text`` with the section between the markers replaced by ``section``."""
    start, end = text.find(START), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"README.md lacks the {START} ... {END} markers")
    return f"{text[: start + len(START)]}\n{section}\n{text[end:]}"


def _test_module() -> Any:
    spec = importlib.util.spec_from_file_location("test_reliability", ROOT / "tests" / "test_reliability.py")
    if spec is None or spec.loader is None:
        raise ImportError("cannot load tests/test_reliability.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 when README.md differs")
    args = parser.parse_args(argv)
    tests = _test_module()
    section = render_table(tests.CASES, tests.MEASURED, tests.PLACEHOLDERS)
    text = README.read_text(encoding="utf-8")
    if readme_section(text) == section:
        return 0
    if args.check:
        print("README.md's reliability section is out of date: run scripts/reliability_table.py", file=sys.stderr)
        return 1
    README.write_text(with_section(text, section), encoding="utf-8")
    print(f"wrote the reliability section of {README}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
