"""Reading YAML from untrusted files: plain data only, bounded in size, depth and expansion.

PyYAML's ``SafeLoader`` already refuses ``!!python/*`` tags; on top of it this loader refuses
duplicate mapping keys (YAML would silently keep the last), non-string keys, nesting deeper than
``MAX_YAML_DEPTH``, recursive aliases and alias bombs (the node count with aliases expanded is
capped at ``MAX_YAML_NODES`` before anything is constructed). Every refusal is one ``ScenarioError``
line with the position in the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Union

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from tidyplan.errors import ScenarioError
from tidyplan.model.limits import MAX_FILE_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES, clip, quote

_MERGE = "tag:yaml.org,2002:merge"


class _Refusal(Exception):
    """A limit broken while reading; ``where`` is ``line L, column C`` (or empty)."""

    def __init__(self, where: str, message: str):
        super().__init__(message)
        self.where = where
        self.message = message


def _where(mark: Any) -> str:
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""


class _Loader(yaml.SafeLoader):
    """SafeLoader with a nesting cap, duplicate-key and non-string-key refusal."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Node:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _Refusal(_where(self.peek_event().start_mark),
                               f"YAML nested more than {MAX_YAML_DEPTH} levels deep; a scenario file needs about 5")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> dict:
        if isinstance(node, MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE:
                    continue
                key = self.construct_object(key_node, deep=True)
                if not isinstance(key, str):
                    raise _Refusal(_where(key_node.start_mark),
                                   f"mapping key {quote(key)} ({type(key).__name__}) is not a name; keys must be text: quote it")
                if key in seen:
                    raise _Refusal(_where(key_node.start_mark),
                                   f"duplicate key {quote(key)} (first at {seen[key]}); give each key once")
                seen[key] = _where(key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


def _expanded_size(root: Node) -> int:
    """Nodes in ``root`` with every alias expanded (memoised, so bombs cost nothing to count)."""
    size: dict[int, int] = {}
    active: set[int] = set()
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            active.discard(key)
            if isinstance(node, SequenceNode):
                kids = node.value
            elif isinstance(node, MappingNode):
                kids = [n for pair in node.value for n in pair]
            else:
                kids = []
            total = 1 + sum(size[id(k)] for k in kids)
            size[key] = total
            if total > MAX_YAML_NODES:
                raise _Refusal(_where(node.start_mark),
                               f"the YAML expands to more than {MAX_YAML_NODES} nodes (anchors and aliases "
                               f"included); write the data out or use fewer aliases")
            continue
        if key in size:
            continue
        if key in active:
            raise _Refusal(_where(node.start_mark), "recursive YAML alias (a node that contains itself); remove it")
        if isinstance(node, ScalarNode):
            size[key] = 1
            continue
        active.add(key)
        stack.append((node, True))
        kids = node.value if isinstance(node, SequenceNode) else [n for pair in node.value for n in pair]
        for k in kids:
            if id(k) not in size:
                stack.append((k, False))
    return size[id(root)]


def read_text(path: Union[str, Path]) -> str:
    """The text of a scenario file, refused if missing, unreadable or over ``MAX_FILE_BYTES``."""
    name = str(path)
    p = Path(path)
    try:
        n = p.stat().st_size
        if p.is_dir():
            raise IsADirectoryError(name)
    except FileNotFoundError:
        raise ScenarioError(name, "", "file not found") from None
    except (OSError, ValueError) as exc:
        raise ScenarioError(name, "", f"cannot read file: {clip(exc)}") from None
    if n > MAX_FILE_BYTES:
        raise ScenarioError(name, "", f"file is {n / 2**20:.1f} MiB, over the limit of {MAX_FILE_BYTES // 2**20} MiB "
                                      f"for a scenario file (tidyplan.model.limits.MAX_FILE_BYTES); use random: or rects")
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise ScenarioError(name, "", f"file is over the limit of {MAX_FILE_BYTES // 2**20} MiB")
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(name, "", f"cannot read file: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(name, "", f"cannot read file: {clip(exc)}") from None


def load_documents(text: str, name: str = "<yaml>") -> list:
    """Every YAML document of ``text`` as plain Python data (None for empty ones)."""
    loader = _Loader(text)
    docs = []
    try:
        while loader.check_node():
            node = loader.get_node()
            _expanded_size(node)
            docs.append(loader.construct_document(node))
    except _Refusal as exc:
        raise ScenarioError(name, exc.where, exc.message) from None
    except yaml.constructor.ConstructorError as exc:
        where = _where(exc.problem_mark or exc.context_mark)
        problem = str(exc.problem or exc)
        if "constructor for the tag" in problem:
            tag = problem.split("tag", 1)[1].strip().strip("'")
            problem = (f"unsupported YAML tag {quote(tag.replace('tag:yaml.org,2002:', '!!'))}; scenario files hold "
                       f"plain data only (mappings, lists, strings, numbers): remove the tag")
        raise ScenarioError(name, where, f"YAML error: {clip(problem, 200)}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = _where(mark) or "unknown position"
        raise ScenarioError(name, where, f"YAML syntax error: {clip(exc.problem or exc, 200)}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(name, "", f"YAML error: {clip(exc, 200)}") from None
    except RecursionError:
        raise ScenarioError(name, "", f"YAML nested too deeply; a scenario file needs about 5 levels") from None
    except ValueError as exc:  # e.g. an integer literal with more digits than Python converts
        what = "an integer with more than 4300 digits" if "digits" in str(exc) else clip(exc, 120)
        raise ScenarioError(name, "", f"YAML value out of range: {what}; use a number in the documented range") from None
    finally:
        loader.dispose()
    return docs
