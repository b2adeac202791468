"""Strict YAML reading with line numbers.

The spec file is composed (not constructed) with PyYAML's safe composer, and the node
graph is turned into :class:`Node` objects that keep the 1-based line of every value and
the raw text of every scalar. The raw text matters: YAML 1.1 reads ``1e-10`` as a string
and ``010`` as 8, so cdyn interprets numbers from the text itself.

Refused here, with the line: duplicate keys, anchors and aliases (alias bombs and cyclic
structures), explicit tags (``!!python/object`` and friends), non-string keys, deep
nesting, files over :data:`MAX_FILE_BYTES`, text that is not UTF-8.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from cdyn.engine.errors import Problem, SpecError

#: Largest spec file accepted (bytes).
MAX_FILE_BYTES = 1 << 20
#: Deepest nesting of mappings/sequences accepted.
MAX_NESTING = 32
#: Most values (scalars, mappings, sequences) accepted in one file. A spec has hundreds;
#: the cap keeps the worst case (a 1 MiB flow list of 300,000 numbers) well under a second.
MAX_YAML_NODES = 20_000

# libyaml's parser where PyYAML has it (it scans 1 MiB in ~0.1 s; the pure-Python scanner
# took 20 s on a 600 kB flow list). Both give the same events, marks and nodes.
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader) if yaml.__with_libyaml__ \
    else yaml.SafeLoader

_STANDARD_TAGS = {
    "tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool", "tag:yaml.org,2002:null", "tag:yaml.org,2002:seq",
    "tag:yaml.org,2002:map", "tag:yaml.org,2002:timestamp",
}


@dataclass
class Node:
    """A YAML value with its position.

    Attributes
    ----------
    kind : {"map", "seq", "scalar"}
    line : int
        1-based line where the value starts.
    items : dict or list
        For "map": ``{key: Node}`` (keys are str); for "seq": ``[Node]``.
    text : str
        For "scalar": the raw scalar text as written (quotes removed).
    tag : str
        The resolved YAML tag ("null", "bool", "int", "float", "str", ...).
    quoted : bool
        Whether the scalar was quoted (a quoted scalar is always a string).
    key_lines : dict
        For "map": the line of each key.
    """

    kind: str
    line: int
    items: dict | list = field(default_factory=dict)
    text: str = ""
    tag: str = ""
    quoted: bool = False
    key_lines: dict = field(default_factory=dict)

    @property
    def is_null(self) -> bool:
        return self.kind == "scalar" and self.tag == "null"

    def describe(self) -> str:
        if self.kind == "map":
            return "a mapping"
        if self.kind == "seq":
            return "a list"
        return {"null": "null", "bool": "a boolean", "int": "a number", "float": "a number"}.get(
            self.tag, "a string")


def read_spec_file(path: Path) -> tuple[str, Node]:
    """Read and compose a spec file.

    Returns
    -------
    text : str
        The file's text, as given (stored in results for reproducibility).
    root : Node
        The composed document.

    Raises
    ------
    SpecError
        For unreadable files and every YAML-level problem.
    """
    source = str(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise SpecError(source, [Problem("file", f"cannot read spec: {exc.strerror}")]) from None
    if size > MAX_FILE_BYTES:
        raise SpecError(source, [Problem(
            "file", f"spec file is too large ({size} bytes; at most {MAX_FILE_BYTES})")])
    if path.is_dir():  # before open(), whose "Is a directory" says less
        raise SpecError(source, [Problem("file", "is a directory, not a spec file")])
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise SpecError(source, [Problem("file", f"cannot read spec: {exc.strerror}")]) from None
    return parse_spec_text(raw, source)


def parse_spec_text(raw: bytes | str, source: str = "<spec>") -> tuple[str, Node]:
    """Compose YAML text into a :class:`Node` tree (see :func:`read_spec_file`)."""
    if isinstance(raw, bytes):
        if len(raw) > MAX_FILE_BYTES:
            raise SpecError(source, [Problem("file", "spec file is too large")])
        if b"\x00" in raw:
            raise SpecError(source, [Problem("file", "spec is not a text file (NUL bytes)")])
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise SpecError(source, [Problem(
                "file", f"spec is not valid UTF-8 text (byte {exc.start})")]) from None
    else:
        text = raw
        if len(text) > MAX_FILE_BYTES or len(text.encode("utf-8", "replace")) > MAX_FILE_BYTES:
            raise SpecError(source, [Problem("file", "spec is too large (at most "
                                             f"{MAX_FILE_BYTES} bytes)")])
    _refuse_deep_flow_nesting(text, source)
    _refuse_anchors_and_tags(text, source)
    try:
        documents = list(yaml.compose_all(text, Loader=_LOADER))
    except yaml.MarkedYAMLError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark else None
        what = exc.problem or str(exc)
        raise SpecError(source, [Problem("yaml", f"invalid YAML: {_one_line(what)}", line)]) \
            from None
    except yaml.YAMLError as exc:
        raise SpecError(source, [Problem("yaml", f"invalid YAML: {_one_line(exc)}")]) from None
    except RecursionError:
        raise SpecError(source, [Problem("yaml", "YAML is nested too deeply")]) from None
    if len(documents) != 1 or documents[0] is None:
        message = "spec is empty" if not documents or documents[0] is None else \
            "spec must contain exactly one YAML document"
        raise SpecError(source, [Problem("file", message)])
    converter = _Converter(source)
    root = converter.convert(documents[0])
    if converter.problems:
        raise SpecError(source, converter.problems)
    return text, root


def _refuse_deep_flow_nesting(text: str, source: str) -> None:
    """Refuse flow collections ([..], {..}) nested deeper than MAX_NESTING before PyYAML's
    scanner sees them (it does quadratic work on deep flow nesting: 10,000 '[' take ~12 s).
    Quoted scalars and comments are skipped."""
    depth = 0
    line = 1
    quote = ""
    i, size = 0, len(text)
    while i < size:
        ch = text[i]
        if ch == "\n":
            line += 1
            if quote == "'" or quote == "":
                pass
        if quote:
            if ch == "\\" and quote == '"':
                i += 2
                continue
            if ch == quote:
                quote = ""
        elif ch in "'\"" and (i == 0 or text[i - 1] in " \t[{,:\n"):
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1] in " \t\n"):
            end = text.find("\n", i)
            i = size if end < 0 else end
            continue
        elif ch in "[{":
            depth += 1
            if depth > MAX_NESTING:
                raise SpecError(source, [Problem(
                    "yaml", f"YAML is nested too deeply (more than {MAX_NESTING} levels)", line)])
        elif ch in "]}":
            depth = max(0, depth - 1)
        i += 1


def _refuse_anchors_and_tags(text: str, source: str) -> None:
    """Scan the event stream: anchors, aliases and explicit tags are refused up front,
    before any structure is built (so alias bombs cost nothing), and so are files with more
    than MAX_YAML_NODES values (the scan stops there, before composing anything)."""
    found: dict[str, list[int | None]] = {}  # message -> its lines, in file order
    values = 0
    try:
        for event in yaml.parse(text, Loader=_LOADER):
            line = event.start_mark.line + 1 if event.start_mark else None
            if isinstance(event, yaml.ScalarEvent | yaml.CollectionStartEvent):
                values += 1
                if values > MAX_YAML_NODES:
                    raise SpecError(source, [Problem(
                        "yaml", f"spec has too many values (more than {MAX_YAML_NODES})",
                        line)])
            if isinstance(event, yaml.AliasEvent):
                found.setdefault("aliases (*name) are not allowed", []).append(line)
            elif getattr(event, "anchor", None):
                found.setdefault("anchors (&name) are not allowed", []).append(line)
            # The parser sets `tag` only where one is written explicitly (`!!python/...`,
            # `!foo`); the standard YAML tags are harmless and allowed.
            tag = getattr(event, "tag", None)
            if tag is not None and tag not in _STANDARD_TAGS:
                found.setdefault(f"tags are not allowed ({tag})", []).append(line)
    except yaml.MarkedYAMLError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark else None
        raise SpecError(source, [Problem("yaml", f"invalid YAML: {_one_line(exc.problem)}",
                                         line)]) from None
    except yaml.YAMLError as exc:
        raise SpecError(source, [Problem("yaml", f"invalid YAML: {_one_line(exc)}")]) from None
    if found:
        raise SpecError(source, [_once(message, lines) for message, lines in found.items()])


#: Lines a repeated YAML problem lists after its count.
REPEATED_LINES_SHOWN = 5


def _once(message: str, lines: list[int | None]) -> Problem:
    """One problem for a message found on many lines: at the first, with the count (a file
    of many aliases says so once, not once per alias)."""
    if len(lines) == 1:
        return Problem("yaml", message, lines[0])
    shown = ", ".join(str(x) for x in lines[:REPEATED_LINES_SHOWN] if x is not None)
    more = ", ..." if len(lines) > REPEATED_LINES_SHOWN else ""
    return Problem("yaml", f"{message} ({len(lines)} times, on lines {shown}{more})",
                   lines[0])


class _Converter:
    def __init__(self, source: str):
        self.source = source
        self.problems: list[Problem] = []
        self.count = 0

    def convert(self, node: yaml.Node, depth: int = 0, path: str = "") -> Node:
        self.count += 1
        line = node.start_mark.line + 1
        if depth > MAX_NESTING or self.count > MAX_YAML_NODES:
            raise SpecError(self.source, [Problem(path or "yaml", "YAML is nested too deeply "
                                                  "or has too many values", line)])
        if isinstance(node, yaml.MappingNode):
            result = Node("map", line, items={})
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode) or _short_tag(key_node.tag) not in (
                        "str", "int", "float", "bool", "null"):
                    self.problems.append(Problem(path or "spec", "keys must be plain names",
                                                 key_node.start_mark.line + 1))
                    continue
                key = key_node.value
                key_line = key_node.start_mark.line + 1
                if not key.strip() or not key.isprintable():
                    # An empty key or one with a line break ('' or '0\n') would make a
                    # malformed message line ("FILE:1: : ...").
                    self.problems.append(Problem(path or "spec", "keys must be non-empty "
                                                 "names without line breaks or control "
                                                 "characters", key_line))
                    continue
                child_path = f"{path}.{key}" if path else key
                if key in result.items:
                    self.problems.append(Problem(
                        child_path, f"duplicate key '{key}' (first on line "
                        f"{result.key_lines[key]})", key_line))
                    continue
                result.key_lines[key] = key_line
                result.items[key] = self.convert(value_node, depth + 1, child_path)
            return result
        if isinstance(node, yaml.SequenceNode):
            return Node("seq", line, items=[
                self.convert(child, depth + 1, f"{path}[{i}]") for i, child in enumerate(node.value)
            ])
        quoted = node.style in ("'", '"', "|", ">")
        return Node("scalar", line, text=node.value, tag=_short_tag(node.tag), quoted=quoted)


def _one_line(message: object) -> str:
    """PyYAML's messages may span lines (the reader adds the position on a second one)."""
    return " ".join(str(message).split())


def _short_tag(tag: str) -> str:
    return tag.rsplit(":", 1)[-1] if tag.startswith("tag:yaml.org,2002:") else tag
