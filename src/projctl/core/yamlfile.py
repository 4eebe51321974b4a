"""YAML read strictly: a key given twice in one mapping is an error naming both lines.

PyYAML keeps the last of two equal keys without a word, so a robot file or a study with
``home:`` twice would run on whichever came last. Every YAML file projctl reads goes through
:func:`parse`."""

from __future__ import annotations

from typing import Any

import yaml


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping gives the same key twice; ``problem_mark`` is the second one."""


class _StrictLoader(yaml.SafeLoader):
    pass


def _mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            first = seen.get(key)
        except TypeError:  # an unhashable key: the constructor below says so
            continue
        line = key_node.start_mark.line + 1
        if first is not None:
            raise DuplicateKeyError(None, None, f"the key {key!r} is given twice, on lines {first} and {line}: "
                                    "keep one", key_node.start_mark)
        seen[key] = line
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def parse(text: str) -> Any:
    """The YAML document of ``text``, refusing duplicate keys (:class:`DuplicateKeyError`, a
    ``yaml.YAMLError``); safe (no arbitrary objects)."""
    return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)


def message(exc: yaml.YAMLError) -> str:
    """One line for a YAML error: "line L: what is wrong" (without PyYAML's excerpt)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
    return f"line {mark.line + 1}: {problem}" if mark is not None else str(problem)
