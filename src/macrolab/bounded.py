"""Reading untrusted files within bounds: what a loader does before it looks at a field.

A file a user hands to macrolab (a macro library, a demo file, a checkpoint) may be damaged or
hostile. Python's own parsers have no bounds of their own that end in one clear message: JSON
nested 200,000 deep raises ``RecursionError``, a 5,001-digit integer ``ValueError`` (Python's
int-string limit), a 2 MB gzip file can expand to gigabytes, and a YAML file's aliases can
repeat one list until it has billions of entries. These helpers read with limits and raise
:class:`TooLarge` naming the bound, which each loader turns into its one-line
:class:`~macrolab.errors.DataFileError`.

The bounds are generous for every real file (a macro library is kilobytes, a demo file of ten
races a few megabytes) and are ours, not any standard's.
"""

from __future__ import annotations

import gzip
import io
import json
import os
import re
import zlib
from collections.abc import Callable
from typing import Any

MAX_DEPTH = 64  # nesting of lists and mappings; a macro library needs 5
MAX_INT_DIGITS = 40  # a 128-bit seed has 39 digits
MAX_NODES = 1_000_000  # values in one parsed document, YAML aliases counted each time used
MAX_FILE_BYTES = 256 * 1024**2  # a file read whole, and a gzip file's expanded size


class TooLarge(ValueError):
    """A file passes one of this module's bounds; the message says which."""


def read_bytes(path: str | os.PathLike[str], limit: int = MAX_FILE_BYTES) -> bytes:
    """The file's bytes, refusing one larger than ``limit`` before reading it."""
    with open(path, "rb") as handle:
        size = os.fstat(handle.fileno()).st_size
        if size > limit:
            raise TooLarge(f"is {size:,} bytes, more than the {limit:,} bytes macrolab reads")
        data = handle.read(limit + 1)
    if len(data) > limit:  # a file that grew, or a special file with no size
        raise TooLarge(f"is more than the {limit:,} bytes macrolab reads")
    return data


def gunzip(data: bytes, limit: int = MAX_FILE_BYTES) -> bytes:
    """``data`` decompressed, refusing to expand it past ``limit`` bytes (a gzip bomb).

    Raises ``OSError``/``EOFError``/``zlib.error`` for damaged data, as :mod:`gzip` does.
    """
    with gzip.GzipFile(fileobj=io.BytesIO(data)) as stream:
        out = stream.read(limit + 1)
    if len(out) > limit:
        raise TooLarge(f"expands to more than {limit:,} bytes (a gzip bomb?)")
    return out


GZIP_ERRORS = (OSError, EOFError, zlib.error)

_STRUCTURE = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def json_depth(text: str, limit: int = MAX_DEPTH) -> int:
    """How deep the lists and objects of JSON ``text`` nest (stops counting past ``limit``)."""
    depth = deepest = 0
    for match in _STRUCTURE.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > limit:
                    return deepest
        elif token in "]}":
            depth -= 1
    return deepest


def _bounded_int(digits: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        if len(text.lstrip("-")) > digits:
            raise TooLarge(f"has an integer of {len(text.lstrip('-')):,} digits (at most {digits})")
        return int(text)

    return parse


def _no_constant(text: str) -> float:
    raise json.JSONDecodeError(f"{text} is not JSON (write a number or null)", text, 0)


def loads_json(
    text: str, *, max_depth: int = MAX_DEPTH, max_int_digits: int = MAX_INT_DIGITS
) -> Any:
    """``json.loads`` with a nesting bound and an integer-size bound.

    ``NaN`` and ``Infinity`` (which Python's json accepts) are refused too: they are not JSON.
    Raises :class:`TooLarge` or ``json.JSONDecodeError``.
    """
    if json_depth(text, max_depth) > max_depth:
        raise TooLarge(f"nests lists or objects more than {max_depth} deep")
    try:
        return json.loads(text, parse_int=_bounded_int(max_int_digits), parse_constant=_no_constant)
    except RecursionError:  # not reached past the depth check; kept as the last guard
        raise TooLarge(f"nests lists or objects more than {max_depth} deep") from None


def count_nodes(value: Any, limit: int = MAX_NODES) -> int:
    """How many values ``value`` holds, a shared list (a YAML alias) counted each time it is used.

    Each distinct list or mapping is visited once (its count is remembered), so an alias bomb
    costs its size on disk, not its expanded size; iterative, so depth costs no stack. Raises
    :class:`TooLarge` past ``limit``, or for a list that contains itself (``&a [*a]``).
    """
    counts: dict[int, int] = {}
    open_ids: set[int] = set()
    stack: list[tuple[Any, bool]] = [(value, False)]
    while stack:
        item, children_done = stack.pop()
        if not isinstance(item, dict | list | tuple):
            continue
        key = id(item)
        children = [*item.keys(), *item.values()] if isinstance(item, dict) else list(item)
        if children_done:
            total = 1 + sum(counts.get(id(child), 1) for child in children)
            if total > limit:
                raise TooLarge(f"holds more than {limit:,} values (aliases repeating a list?)")
            counts[key] = total
            open_ids.discard(key)
            continue
        if key in counts:
            continue
        if key in open_ids:
            raise TooLarge("has a list or mapping that contains itself")
        open_ids.add(key)
        stack.append((item, True))
        for child in children:
            if isinstance(child, dict | list | tuple):
                if id(child) in open_ids:
                    raise TooLarge("has a list or mapping that contains itself")
                stack.append((child, False))
    return counts.get(id(value), 1)


def loads_yaml(text: str, *, max_depth: int = MAX_DEPTH) -> Any:
    """``yaml.safe_load`` bounded in nesting, integer size and values after aliases.

    Raises :class:`TooLarge` or ``yaml.YAMLError``.
    """
    import yaml

    # The composer recurses once per level; a cheap upper bound on the depth first.
    if _yaml_depth_bound(text) > max_depth * 4:
        raise TooLarge(f"nests lists or mappings more than {max_depth} deep")
    try:
        document = yaml.safe_load(text)
    except RecursionError:
        raise TooLarge(f"nests lists or mappings more than {max_depth} deep") from None
    except ValueError as error:  # int('1' * 5001): Python's int-string limit
        if isinstance(error, yaml.YAMLError):
            raise
        raise TooLarge(
            f"has a number too large to read ({' '.join(str(error).split())[:80]})"
        ) from None
    count_nodes(document)
    _check_ints(document)
    return document


def _yaml_depth_bound(text: str) -> int:
    """An upper bound on YAML flow nesting (brackets), and on block nesting by indentation."""
    flow = json_depth(text, 10**9)  # counts brackets outside double-quoted strings
    indent = max((len(line) - len(line.lstrip(" -")) for line in text.splitlines()), default=0)
    return max(flow, indent // 2)


def _check_ints(value: Any, digits: int = MAX_INT_DIGITS) -> None:
    """Refuse an integer of more than ``digits`` digits anywhere (each shared list once)."""
    seen: set[int] = set()
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, int) and not isinstance(item, bool):
            if item.bit_length() > digits * 3.33:  # bits per decimal digit: log2(10)
                about = int(item.bit_length() * 0.30103)  # no str(): hex has no digit limit
                raise TooLarge(f"has an integer of about {about:,} digits (at most {digits})")
        elif isinstance(item, dict | list | tuple) and id(item) not in seen:
            seen.add(id(item))
            stack.extend([*item.keys(), *item.values()] if isinstance(item, dict) else item)
