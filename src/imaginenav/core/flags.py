"""One way to make a command line: argparse flags generated from config dataclasses.

Every ``imaginenav`` command builds its flags here: each field of a config dataclass becomes
``--field-name``, with the attribute docstring under the field as its help and its default shown;
the type comes from the annotation (``bool`` as ``--x/--no-x``, ``int``, ``float``, ``str``,
``Literal[...]`` as choices, ``tuple``/``list`` of a scalar as several values, ``X | None``).
:func:`add_config_argument` adds ``--config FILE`` (YAML or JSON) to a parser: the file's keys are
that parser's flags (``max_steps`` or ``max-steps``), applied where ``--config`` stands on the command
line, so flags after it override the file. Unknown keys are an error naming them.
:func:`given_flags` says which generated flags were set (on the command line or by the file), so
that a command can refuse a flag it would not use even when its value equals the default.

We wrote this instead of taking tyro, draccus or jsonargparse: the commands keep flag spellings that
people and scripts already use (``--planner-opt k=v`` repeated, ``--resolution W H``, aliases such as
``--out`` for ``out_dir``), which those libraries would rename to their nested ``--a.b`` scheme, and
the whole mechanism is this one module over the standard library's argparse. Imports: the standard
library only (PyYAML when a YAML file is read).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from imaginenav.core.errors import InputError

__all__ = [
    "FlagsError",
    "field_docs",
    "add_dataclass_arguments",
    "dataclass_from_args",
    "add_config_argument",
    "load_config_file",
    "given_flags",
]

T = TypeVar("T")


class FlagsError(InputError, ValueError):
    """A config file or a dataclass the flag generator cannot use; the message is one line."""


def field_docs(cls: type) -> dict[str, str]:
    """Attribute docstrings of a dataclass and its bases (the string literal right under a field)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object:
            continue
        try:
            tree = ast.parse(inspect.getsource(klass).lstrip())
        except (OSError, TypeError, SyntaxError, IndentationError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, following in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                value = following.value if isinstance(following, ast.Expr) else None
                if isinstance(value, ast.Constant) and isinstance(value.value, str):
                    docs[node.target.id] = " ".join(value.value.split())
    return docs


_GIVEN_ATTRIBUTE = "_flags_given"
"""The namespace attribute holding the destinations of the flags that were set (a set)."""


def _mark_given(namespace: argparse.Namespace, dest: str) -> None:
    given = getattr(namespace, _GIVEN_ATTRIBUTE, None)
    if given is None:
        given = set()
        setattr(namespace, _GIVEN_ATTRIBUTE, given)  # a subparser's namespace is copied into its parent's
    given.add(dest)


def given_flags(namespace: argparse.Namespace | Mapping[str, Any]) -> frozenset[str]:
    """The destinations of the generated flags that were set on the command line or by ``--config``
    (the others hold their defaults)."""
    values = vars(namespace) if isinstance(namespace, argparse.Namespace) else namespace
    return frozenset(values.get(_GIVEN_ATTRIBUTE) or ())


class _GivenStoreAction(argparse._StoreAction):
    """argparse's store, noting that the flag was given."""

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, option_string: str | None = None
    ) -> None:
        super().__call__(parser, namespace, values, option_string)
        _mark_given(namespace, self.dest)


class _GivenBooleanOptionalAction(argparse.BooleanOptionalAction):
    """``--x/--no-x``, noting that the flag was given."""

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, option_string: str | None = None
    ) -> None:
        super().__call__(parser, namespace, values, option_string)
        _mark_given(namespace, self.dest)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _strip_optional(tp: Any) -> tuple[Any, bool]:
    """``X | None`` -> (X, True); anything else -> (tp, False)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0], True
    return tp, False


def _parse_bool(text: str) -> bool:
    lowered = str(text).strip().lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _argument_spec(tp: Any, name: str) -> dict[str, Any] | None:
    """argparse keyword arguments for a field of type ``tp``; None for a type with no flag form."""
    tp, optional = _strip_optional(tp)
    origin = typing.get_origin(tp)
    if tp is bool:
        return {"bool": True, "optional": optional}
    if tp in (int, float, str):
        return {"type": tp}
    if tp is Path:
        return {"type": Path}
    if origin is typing.Literal:
        values = typing.get_args(tp)
        kinds = {type(v) for v in values}
        if len(kinds) != 1 or kinds.pop() not in (int, float, str):
            return None
        return {"type": type(values[0]), "choices": list(values)}
    if origin in (tuple, list, Sequence) or tp in (tuple, list):
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        element = args[0] if args else str
        if len(set(args)) > 1 or element not in (int, float, str):
            return None
        fixed = len(typing.get_args(tp)) if origin is tuple and Ellipsis not in typing.get_args(tp) else None
        return {"type": element, "nargs": fixed if fixed else "+", "sequence": tuple if origin is tuple else list}
    return None


def add_dataclass_arguments(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    cls: type,
    *,
    prefix: str = "",
    aliases: Mapping[str, Sequence[str]] | None = None,
    choices: Mapping[str, Sequence[Any]] | None = None,
    exclude: Sequence[str] = (),
    defaults: Any = None,
) -> list[str]:
    """Add one flag per field of dataclass ``cls`` to ``parser``; returns the fields added.

    ``prefix`` is put before each flag and destination (``prefix="agent_"`` gives ``--agent-x`` into
    ``args.agent_x``). ``aliases`` maps a field to extra flags (``{"out_dir": ["--out"]}``),
    ``choices`` a field to its allowed values. ``defaults`` is an instance whose values are the flags'
    defaults (default: ``cls()``). Fields listed in ``exclude``, nested dataclasses and fields whose
    type has no flag form are left out (say in the command what sets them).
    """
    if not dataclasses.is_dataclass(cls):
        raise FlagsError(f"{cls!r} is not a dataclass")
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    base = defaults if defaults is not None else cls()
    added: list[str] = []
    for f in dataclasses.fields(cls):
        if f.name in exclude or not f.init:
            continue
        spec = _argument_spec(hints.get(f.name, str), f.name)
        if spec is None:
            continue
        dest = prefix + f.name
        flags = [_flag(dest), *((aliases or {}).get(f.name, ()))]
        default = getattr(base, f.name)
        help_text = docs.get(f.name, "")
        help_text = f"{help_text} (default: {default})" if help_text else f"(default: {default})"
        kwargs: dict[str, Any] = {"dest": dest, "default": default, "help": help_text.replace("%", "%%")}
        if spec.get("bool"):
            kwargs["action"] = _GivenBooleanOptionalAction
        else:
            kwargs["action"] = _GivenStoreAction
            kwargs["type"] = spec["type"]
            if "nargs" in spec:
                kwargs["nargs"] = spec["nargs"]
            allowed = (choices or {}).get(f.name, spec.get("choices"))
            if allowed is not None:
                kwargs["choices"] = list(allowed)
        parser.add_argument(*flags, **kwargs)
        added.append(f.name)
    return added


def dataclass_from_args(
    cls: type[T], namespace: argparse.Namespace | Mapping[str, Any], *, prefix: str = "", base: T | None = None
) -> T:
    """An instance of ``cls`` from parsed flags: the fields present in ``namespace`` (under
    ``prefix``), the others from ``base`` (default: ``cls()``'s defaults). Sequences are converted to
    the field's container type (a tuple field gets a tuple)."""
    values = vars(namespace) if isinstance(namespace, argparse.Namespace) else dict(namespace)
    hints = typing.get_type_hints(cls)
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        key = prefix + f.name
        if key not in values or not f.init:
            continue
        value = values[key]
        spec = _argument_spec(hints.get(f.name, str), f.name)
        if value is not None and spec is not None and "sequence" in spec:
            value = spec["sequence"](value)
        changes[f.name] = value
    start = base if base is not None else cls()
    return dataclasses.replace(start, **changes)  # type: ignore[type-var]


def load_config_file(path: str | Path) -> dict[str, Any]:
    """A YAML (``.yaml``/``.yml``) or JSON file holding one mapping; one-line errors otherwise."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise FlagsError(f"{path}: cannot read the config file ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise FlagsError(f"{path}: not a UTF-8 text file") from exc
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except Exception as exc:  # yaml.YAMLError or json.JSONDecodeError: both name the position
        problem = " ".join(str(exc).split())
        raise FlagsError(
            f"{path}: not valid {'YAML' if path.suffix.lower() in ('.yaml', '.yml') else 'JSON'} ({problem})"
        ) from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise FlagsError(f"{path}: a config file holds one mapping of flag names to values, got {type(data).__name__}")
    return data


def _convert(action: argparse.Action, key: str, value: Any, source: Path) -> Any:
    """A config-file value as the flag would have parsed it."""
    where = f"{source}: {key!r}"
    if isinstance(action, argparse.BooleanOptionalAction) or isinstance(
        action, (argparse._StoreTrueAction, argparse._StoreFalseAction)
    ):
        if isinstance(value, bool):
            return value
        try:
            return _parse_bool(value)
        except argparse.ArgumentTypeError as exc:
            raise FlagsError(f"{where}: {exc}") from exc
    if isinstance(action, argparse._AppendAction):
        # key=value options: a mapping in the file, or a list of "key=value" strings.
        if isinstance(value, Mapping):
            return [f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in value.items()]
        if isinstance(value, list) and all(isinstance(v, str) for v in value):
            return list(value)
        raise FlagsError(f"{where}: expected a mapping or a list of 'key=value' strings")
    convert = action.type if callable(action.type) else (lambda v: v)
    many = action.nargs not in (None, "?")
    out: Any
    try:
        if many:
            items = value if isinstance(value, list) else [value]
            out = [convert(v if not isinstance(v, (int, float)) or action.type in (int, float) else str(v)) for v in items]
        else:
            if isinstance(value, (list, dict)):
                raise FlagsError(f"{where}: expected one value, got {type(value).__name__}")
            out = convert(value)
    except (TypeError, ValueError, argparse.ArgumentTypeError) as exc:
        if isinstance(exc, FlagsError):
            raise
        raise FlagsError(f"{where}: {exc}") from exc
    if action.choices is not None:
        for item in out if many else [out]:
            if item not in action.choices:
                raise FlagsError(f"{where}: {item!r} is not one of {list(action.choices)}")
    if isinstance(action.nargs, int) and len(out) != action.nargs:
        raise FlagsError(f"{where}: expected {action.nargs} values, got {len(out)}")
    return out


def add_config_argument(parser: argparse.ArgumentParser) -> None:
    """``--config FILE``: set this parser's flags from a YAML/JSON file (flags after it win)."""

    class _ConfigFileAction(argparse.Action):
        def __call__(
            self, p: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, option_string: str | None = None
        ) -> None:
            source = Path(str(values))
            try:
                data = load_config_file(source)
                by_dest = {a.dest: a for a in parser._actions if a.dest not in (argparse.SUPPRESS, "help", self.dest)}
                unknown = sorted(k for k in data if str(k).replace("-", "_") not in by_dest)
                if unknown:
                    raise FlagsError(f"{source}: unknown key(s) {unknown}; known: {sorted(by_dest)}")
                for key, value in data.items():
                    dest = str(key).replace("-", "_")
                    setattr(namespace, dest, _convert(by_dest[dest], str(key), value, source))
                    _mark_given(namespace, dest)
            except FlagsError as exc:
                p.error(str(exc))
            setattr(namespace, self.dest, str(source))

    parser.add_argument(
        "--config",
        action=_ConfigFileAction,
        metavar="FILE",
        default=None,
        help="YAML or JSON file of this command's flags (keys are flag names); flags after it override it",
    )
