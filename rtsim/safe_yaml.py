"""Reading YAML a user gave us, so that no file can hang, exhaust memory or end in a traceback.

What :func:`load_yaml_file` and :func:`load_yaml_text` refuse, each with a message naming the file,
the line and the reason:

- a file over :data:`MAX_FILE_BYTES`, binary data (NUL bytes), text that is not UTF-8 (UTF-16 and
  UTF-32 with a byte-order mark are decoded);
- duplicate keys in one mapping (YAML says keys are unique; PyYAML keeps the last one silently);
- aliases that, expanded, make a document of more than :data:`MAX_NODES` nodes (a "billion laughs"
  bomb is small as written and huge once anything walks it);
- nesting deeper than :data:`MAX_DEPTH`.
"""

from __future__ import annotations

import codecs
import copy
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from rtsim.errors import InputError

#: The largest YAML file read (a scenario with many empirical samples is a few MB).
MAX_FILE_BYTES = 64 * 1024 * 1024
#: The most nodes a document may have once its aliases are expanded.
MAX_NODES = 2_000_000
#: The deepest nesting of mappings and lists.
MAX_DEPTH = 64

_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"), (codecs.BOM_UTF8, "utf-8-sig"),
         (codecs.BOM_UTF16_LE, "utf-16"), (codecs.BOM_UTF16_BE, "utf-16"))


class _NoDuplicateKeys:
    """A SafeLoader's constructor that refuses duplicate keys."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                if isinstance(key_node, ScalarNode):
                    key = self.construct_object(key_node, deep=True)
                    try:
                        hash(key)
                    except TypeError:
                        continue  # the base class reports unhashable keys
                    if key in seen:
                        raise _Duplicate(key, seen[key], key_node.start_mark.line + 1)
                    seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


class _Loader(_NoDuplicateKeys, yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys."""


#: The same with libyaml's parser (PyYAML's C extension), where it is installed: the same nodes and
#: the same constructor, several times faster. Used where the nesting cannot be deep (its composer
#: recurses in C); any error makes the text go through :class:`_Loader`, whose messages are the ones
#: given.
_CLoader = type("_CLoader", (_NoDuplicateKeys, yaml.CSafeLoader), {}) if yaml.__with_libyaml__ else None
#: The most nesting :class:`_CLoader` is given (bounded from above by :func:`_nesting_bound`).
_C_MAX_NESTING = 4000


def _nesting_bound(text: str) -> int:
    """An upper bound of a document's nesting: a level opens only at a new line (indentation), with
    a flow collection, or with a block entry or complex key on the same line."""
    breaks = text.count("\n") + text.count("\r") + text.count("\x85") + text.count("\u2028") + text.count("\u2029")
    return breaks + text.count("[") + text.count("{") + text.count("-") + text.count("?") + 1


class _Duplicate(Exception):
    def __init__(self, key, first_line: int, line: int):
        self.key, self.first_line, self.line = key, first_line, line


def decode_text(raw: bytes, *, file: str | Path | None = None) -> str:
    """Bytes of a text file as str: UTF-8 (or UTF-16/32 with a byte-order mark); binary is refused."""
    for bom, enc in _BOMS:
        if raw.startswith(bom):
            try:
                return raw.decode(enc)
            except UnicodeDecodeError as exc:
                raise InputError(f"not valid {enc.upper().removesuffix('-SIG')} text (bad bytes at offset "
                                 f"{exc.start})", file=file) from None
    nul = raw.find(b"\0")
    if nul >= 0:
        raise InputError(f"binary data, not a text file (NUL byte at offset {nul})", file=file)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); save the "
                         f"file as UTF-8", file=file, field=f"line {line}") from None


def read_text_file(path: str | Path, *, max_bytes: int = MAX_FILE_BYTES) -> str:
    """A user's text file, size-checked and decoded (:func:`decode_text`)."""
    path = Path(path)
    if not path.exists():
        raise InputError("file not found", file=path)
    if path.is_dir():
        raise InputError("is a folder, not a file", file=path)
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise InputError(f"file is {size} bytes, more than the {max_bytes} a YAML file may have", file=path)
        with path.open("rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=path) from None
    if len(raw) > max_bytes:
        raise InputError(f"file is more than the {max_bytes} bytes a YAML file may have", file=path)
    return decode_text(raw, file=path)


def _check_size(root: Node, *, file) -> None:
    """Nodes with aliases expanded (memoised, so a bomb is measured without expanding it) and depth."""
    sizes: dict[int, int] = {}
    # iterative post-order walk: (node, depth, children_done)
    stack: list[tuple[Node, int, bool]] = [(root, 1, False)]
    on_path: set[int] = set()
    while stack:
        node, depth, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            if isinstance(node, SequenceNode):
                kids = node.value
            elif isinstance(node, MappingNode):
                kids = [n for pair in node.value for n in pair]
            else:
                kids = []
            total = 1 + sum(sizes[id(k)] for k in kids)
            if total > MAX_NODES:
                raise InputError(f"the document expands to more than {MAX_NODES} nodes (aliases that refer to "
                                 f"aliases: a YAML bomb?)", file=file,
                                 field=f"line {node.start_mark.line + 1}")
            sizes[key] = total
            continue
        if key in sizes:
            continue
        if depth > MAX_DEPTH:
            raise InputError(f"nested more than {MAX_DEPTH} levels deep", file=file,
                             field=f"line {node.start_mark.line + 1}")
        if key in on_path:
            raise InputError("a recursive alias (a node that contains itself)", file=file,
                             field=f"line {node.start_mark.line + 1}")
        on_path.add(key)
        stack.append((node, depth, True))
        if isinstance(node, SequenceNode):
            kids = node.value
        elif isinstance(node, MappingNode):
            kids = [n for pair in node.value for n in pair]
        else:
            kids = []
        for k in kids:
            if id(k) not in sizes:
                stack.append((k, depth + 1, False))


def load_yaml_text(text: str, *, file: str | Path | None = None) -> Any:
    """One YAML document from ``text``, with the checks of this module."""
    if _CLoader is not None and _nesting_bound(text) <= _C_MAX_NESTING:
        try:
            return _load(_CLoader, text, file)
        except Exception:  # noqa: BLE001 - the pure-Python loader reports it, with its messages
            pass
    return _load(_Loader, text, file)


def _load(loader_class, text: str, file) -> Any:
    loader = loader_class(text)
    try:
        try:
            root = loader.get_single_node()
        except RecursionError:
            raise InputError(f"nested too deeply (more than {MAX_DEPTH} levels)", file=file) from None
        if root is None:
            return None
        _check_size(root, file=file)
        try:
            return loader.construct_document(root)
        except _Duplicate as dup:
            raise InputError(f"duplicate key '{dup.key}' (first on line {dup.first_line})", file=file,
                             field=f"line {dup.line}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else None
        raise InputError(f"not valid YAML: {getattr(exc, 'problem', None) or exc}", file=file, field=where) from None
    finally:
        loader.dispose()


#: Parsed documents by their text (a sweep reads the same platform file for every point it builds):
#: at most this many (of at most ``_PARSED_MAX_CHARS`` each, ``_PARSED_TOTAL_CHARS`` together) are
#: kept, each handed out as a deep copy, so a caller may change what it gets. (The paper set reads
#: its 288 scenario files twice: a limit below that parsed every one again.)
_PARSED_MAX = 4096
_PARSED_MAX_CHARS = 1 << 20
_PARSED_TOTAL_CHARS = 64 << 20
_parsed: dict[str, Any] = {}
_parsed_chars = 0


def load_yaml_file(path: str | Path) -> Any:
    """One YAML document from the file ``path`` (:func:`read_text_file`, :func:`load_yaml_text`).

    The file is read every time; a text parsed before (a well-formed one: errors are not kept) is not
    parsed again."""
    global _parsed_chars
    text = read_text_file(path)
    hit = _parsed.get(text, _MISSING)
    if hit is _MISSING:
        hit = load_yaml_text(text, file=path)
        if len(text) > _PARSED_MAX_CHARS:
            return hit
        if len(_parsed) >= _PARSED_MAX or _parsed_chars + len(text) > _PARSED_TOTAL_CHARS:
            _parsed.clear()
            _parsed_chars = 0
        _parsed[text] = hit
        _parsed_chars += len(text)
    return copy_data(hit)


_MISSING = object()
_ATOMIC = frozenset({str, int, float, bool, type(None)})


def copy_data(obj: Any) -> Any:
    """``copy.deepcopy`` of what YAML gives, faster: dicts and lists are copied here (a part shared in
    ``obj``, as an alias makes it, is shared in the copy too), str, int, float, bool and None are kept,
    anything else goes to ``copy.deepcopy``. The result is the one ``copy.deepcopy`` gives."""
    return _copy(obj, {})


def _copy(obj: Any, memo: dict) -> Any:
    cls = obj.__class__
    if cls in _ATOMIC:
        return obj
    hit = memo.get(id(obj), _MISSING)
    if hit is not _MISSING:
        return hit
    if cls is dict:
        out: Any = {}
        memo[id(obj)] = out
        for k, v in obj.items():
            out[k if k.__class__ in _ATOMIC else _copy(k, memo)] = v if v.__class__ in _ATOMIC else _copy(v, memo)
        return out
    if cls is list:
        out = []
        memo[id(obj)] = out
        for v in obj:
            out.append(v if v.__class__ in _ATOMIC else _copy(v, memo))
        return out
    return copy.deepcopy(obj, memo)
