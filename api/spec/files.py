"""Reading a spec from a dict, a JSON/YAML text or a file, with the limits that keep a hostile
one from exhausting the parser, and the error for what cannot be read as a spec at all."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .study import StudySpec

MAX_SPEC_BYTES = 1_000_000  # a study file or body; the largest real spec (500 values) is ~10 kB


class SpecFileError(ValueError):
    """A study file or text that cannot be read as a spec at all (before validation)."""


def load_spec(source: str | Path | dict[str, Any]) -> StudySpec:
    """A spec from a dict, a JSON/YAML text or a .json/.yaml file.

    Files and texts are limited in size (MAX_SPEC_BYTES) before they are parsed, and YAML
    anchors/aliases are refused: an alias bomb expands exponentially inside the parser."""
    try:
        return _load_spec(source)
    except RecursionError:  # json, PyYAML's composer and pydantic all recurse per level of nesting
        raise SpecFileError(f"the spec is nested deeper than {MAX_SPEC_DEPTH} levels") from None


MAX_SPEC_DEPTH = 64  # far beyond any spec's (its deepest field is 4 levels down)


def _nesting(text: str) -> int:
    """The deepest bracket nesting of a JSON or YAML flow text (strings not excluded: an
    upper bound, checked before any parser recurses)."""
    depth = deepest = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth = max(0, depth - 1)
    return deepest


def _depth(value: Any, limit: int) -> int:
    """Nesting of parsed data, up to `limit` + 1 (YAML block style nests by indentation)."""
    stack = [(value, 1)]
    deepest = 0
    while stack:
        v, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > limit:
            break
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, d + 1) for x in v)
    return deepest


def _load_spec(source: str | Path | dict[str, Any]) -> StudySpec:
    if isinstance(source, dict):
        if _depth(source, MAX_SPEC_DEPTH) > MAX_SPEC_DEPTH:
            raise SpecFileError(f"the spec is nested deeper than {MAX_SPEC_DEPTH} levels")
        return StudySpec.model_validate(source)
    text = str(source)
    path = Path(text)
    if isinstance(source, Path) or ("\n" not in text and len(text) < 4096 and path.suffix in (".yaml", ".yml", ".json")):
        if not path.exists():
            raise SpecFileError(f"{text}: no such file")
        if not path.is_file():
            raise SpecFileError(f"{text}: not a file")
        if path.stat().st_size > MAX_SPEC_BYTES:
            raise SpecFileError(f"{text}: larger than {MAX_SPEC_BYTES} bytes")
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as err:
            raise SpecFileError(f"{path}: cannot be read ({err.__class__.__name__})") from None
    if len(text) > MAX_SPEC_BYTES:
        raise SpecFileError(f"the spec is larger than {MAX_SPEC_BYTES} bytes")
    if _nesting(text) > MAX_SPEC_DEPTH:
        raise SpecFileError(f"the spec is nested deeper than {MAX_SPEC_DEPTH} levels")
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError:
        data = _safe_yaml(text)
    if not isinstance(data, dict):
        raise SpecFileError("a study spec must be a mapping (key: value lines or a JSON object)")
    if _depth(data, MAX_SPEC_DEPTH) > MAX_SPEC_DEPTH:
        raise SpecFileError(f"the spec is nested deeper than {MAX_SPEC_DEPTH} levels")
    return StudySpec.model_validate(data)


def _no_constant(name: str) -> float:
    raise SpecFileError(f"{name} is not a number a study accepts")


def _safe_yaml(text: str) -> Any:
    import yaml

    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
                raise SpecFileError("YAML anchors and aliases are not accepted in a study spec")
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise SpecFileError(f"not valid YAML{where}: {problem}") from None
