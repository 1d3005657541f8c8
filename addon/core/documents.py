"""Parsing the project's JSON documents (`bivar-tf/1`, `bivar-camera/1`) so that no input can trick them.

A document's bytes (read with a size limit by `bivar.io.documents`) are decoded as strict UTF-8,
checked for nesting depth *before* ``json`` parses it (the standard parser
recurses: 1,000 nested lists end in a RecursionError), parsed with integer
literals kept to a sane length (a 400-digit integer would overflow ``float``
later) and with duplicate keys refused. Every failure is the caller's
`BivarError` subclass with one line naming the file, and, for values, the
field (``widgets[2].sigma[0]``).

``real`` is the one number check the parsers share: a JSON number (``int`` or
``float``, never a ``bool`` or a string such as ``"2"``), finite, as a float.
"""
from __future__ import annotations

import json
import math
import numbers
import re

import numpy as np

# Far beyond any transfer function or camera written by hand or by the add-on
# (the samples are < 4 KB); a larger file is not one of ours.
MAX_DOCUMENT_BYTES = 4 << 20
# A transfer function nests 4 deep (document, widgets, widget, colour).
MAX_DEPTH = 16
# Digits of an integer literal: 1e308 has 309.
MAX_INT_DIGITS = 309

_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKETS = np.zeros(256, np.int8)
_BRACKETS[list(b"[{")] = 1
_BRACKETS[list(b"]}")] = -1


def nesting_depth(raw: bytes) -> int:
    """Deepest nesting of ``[`` / ``{`` in a JSON text, brackets inside strings not counted."""
    outside = _STRING.sub(b'""', raw)
    steps = _BRACKETS[np.frombuffer(outside, np.uint8)]
    return int(np.cumsum(steps, dtype=np.int64).max(initial=0))


def _no_duplicates(pairs):
    out = {}
    for key, value in pairs:
        if key in out:
            raise _Refused(f"field {key!r} appears twice in one object")
        out[key] = value
    return out


def _integer(text: str):
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _Refused(f"an integer of {len(text.lstrip('-'))} digits (at most {MAX_INT_DIGITS})")
    return int(text)


class _Refused(Exception):
    """Raised inside ``json.loads`` hooks; turned into the caller's error."""


def parse_json_bytes(raw: bytes, error: type, source: str):
    """Parse a JSON document from bytes with the checks of this module; raise ``error(...)`` on bad input."""
    if len(raw) > MAX_DOCUMENT_BYTES:
        raise error(f"{source}: {len(raw):,} bytes, over the {MAX_DOCUMENT_BYTES:,}-byte limit of a JSON document")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{source}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})") from None
    depth = nesting_depth(raw)
    if depth > MAX_DEPTH:
        raise error(f"{source}: JSON nested {depth} deep, over the limit of {MAX_DEPTH}")
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates, parse_int=_integer)
    except _Refused as exc:
        raise error(f"{source}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise error(f"{source}: not valid JSON (line {exc.lineno} column {exc.colno}: {exc.msg})") from None
    except (ValueError, RecursionError) as exc:   # what json itself may still raise on odd input
        raise error(f"{source}: not valid JSON ({type(exc).__name__}: {exc})") from None


def is_number(value) -> bool:
    """A JSON number: int or float (numpy scalars too), not a bool, not a string."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real(value, error: type, where: str) -> float:
    """``value`` as a finite float, or ``error("<where>: ...")`` saying what it is instead."""
    if not is_number(value):
        raise error(f"{where}: must be a number, got {shown(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise error(f"{where}: must be a finite number, got an integer of {len(str(abs(int(value))))} digits") \
            from None
    if not math.isfinite(number):
        raise error(f"{where}: must be a finite number, got {shown(value)}")
    return number


def shown(value) -> str:
    """``repr(value)``, cut to 60 characters for a message."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


__all__ = ["MAX_DEPTH", "MAX_DOCUMENT_BYTES", "is_number", "nesting_depth", "parse_json_bytes",
           "real", "shown"]
