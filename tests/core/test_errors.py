"""One error path: every error kind for bad input derives from ``InputError`` (which the command
line turns into one line and exit status 2), keeping the built-in base older callers catch."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest

import imaginenav
from imaginenav.core.errors import InputError, OptionError, UnknownOptionError

SUFFIXES = ("InputError", "FormatError", "NotFoundError")
"""Class names that say "bad input": each must derive from InputError."""

NAMED_INPUT_ERRORS = (
    "imaginenav.world.episode_schema:DatasetFormatError",
    "imaginenav.world.episode_schema:DatasetNotFoundError",
    "imaginenav.world.episode_schema:UnknownGoalError",
    "imaginenav.world.episode_schema:UnknownEpisodeError",
    "imaginenav.controllers.geometric:ControllerInputError",
    "imaginenav.agents.fbe:FBEInputError",
    "imaginenav.mapping.evidence:DepthInputError",
    "imaginenav.world.render:RendererInputError",
    "imaginenav.where2imagine.checkpoint:CheckpointError",
    "imaginenav.where2imagine.checkpoint:MissingCheckpointError",
    "imaginenav.compose.build:NotAComponentError",
    "imaginenav.compose.options:UnusedFlagError",
    "imaginenav.core.errors:PlannerInputError",
    "imaginenav.core.flags:FlagsError",
    "imaginenav.core.registry:UnknownComponentError",
    "imaginenav.core.registry:ObjectNotFoundError",
    "imaginenav.eval.methods:UnknownMethodError",
    "imaginenav.eval.runinfo:RunRecordError",
    "imaginenav.eval.results:ResultsFileLockedError",
    "imaginenav.eval.runner:ResumeMismatchError",
)
"""Kinds the survey of issue 17 named (their names need not end in a suffix above)."""


def _package_classes() -> dict[str, type]:
    """Every class defined in the package, by ``module:Name`` (each module imported)."""
    found: dict[str, type] = {}
    for info in pkgutil.walk_packages(imaginenav.__path__, "imaginenav."):
        module = importlib.import_module(info.name)  # every module imports here (optional backends lazily)
        for name, value in vars(module).items():
            if inspect.isclass(value) and value.__module__ == info.name:
                found[f"{info.name}:{name}"] = value
    return found


@pytest.fixture(scope="module")
def package_classes() -> dict[str, type]:
    return _package_classes()


def test_every_input_format_and_not_found_error_derives_from_input_error(package_classes):
    named = {path: cls for path, cls in package_classes.items() if cls.__name__.endswith(SUFFIXES)}
    assert len(named) >= 10, sorted(named)  # the walk found the package's error kinds
    drifted = sorted(path for path, cls in named.items() if not issubclass(cls, InputError))
    assert not drifted, f"derive these from imaginenav.core.errors.InputError: {drifted}"


def test_the_walk_sees_every_class_the_sources_define_with_those_names(package_classes):
    """No module hides an error kind from the walk (a class made in a function, a module that
    failed to import): the sources' ``class X...Error`` statements are all in what was walked."""
    root = Path(imaginenav.__file__).parent
    in_sources = set()
    for path in root.rglob("*.py"):
        module = ".".join(path.relative_to(root.parent).with_suffix("").parts).removesuffix(".__init__")
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and node.name.endswith(SUFFIXES):
                in_sources.add(f"{module}:{node.name}")
    assert in_sources and in_sources <= set(package_classes), sorted(in_sources - set(package_classes))


@pytest.mark.parametrize("path", NAMED_INPUT_ERRORS)
def test_the_surveyed_error_kinds_are_input_errors(path, package_classes):
    assert issubclass(package_classes[path], InputError), path


def test_input_errors_keep_the_bases_older_except_clauses_catch(package_classes):
    expected = {
        "imaginenav.world.episode_schema:DatasetFormatError": ValueError,
        "imaginenav.world.episode_schema:DatasetNotFoundError": FileNotFoundError,
        "imaginenav.world.episode_schema:UnknownGoalError": LookupError,
        "imaginenav.world.episode_schema:UnknownEpisodeError": KeyError,
        "imaginenav.controllers.geometric:ControllerInputError": ValueError,
        "imaginenav.where2imagine.checkpoint:CheckpointError": RuntimeError,
        "imaginenav.where2imagine.checkpoint:MissingCheckpointError": FileNotFoundError,
        "imaginenav.compose.build:NotAComponentError": TypeError,
        "imaginenav.core.registry:UnknownComponentError": KeyError,
        "imaginenav.core.registry:MissingDependencyError": ImportError,
        "imaginenav.core.registry:ObjectNotFoundError": ImportError,
        "imaginenav.core.flags:FlagsError": ValueError,
    }
    for path, base in expected.items():
        assert issubclass(package_classes[path], base), (path, base)
    assert issubclass(UnknownOptionError, OptionError) and issubclass(OptionError, ValueError)


def test_a_key_error_kind_reads_as_its_sentence():
    from imaginenav.world.episode_schema import UnknownEpisodeError

    assert str(UnknownEpisodeError("episode '9' is not in split 'val'")) == "episode '9' is not in split 'val'"
    assert str(FileNotFoundError(2, "No such file", "x")) == "[Errno 2] No such file: 'x'"
    from imaginenav.world.episode_schema import DatasetNotFoundError

    assert str(DatasetNotFoundError("data/val/val.json.gz: no dataset file")) == "data/val/val.json.gz: no dataset file"
