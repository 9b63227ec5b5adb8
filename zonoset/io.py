"""Serialization: dicts tagged by ``"type"`` and JSON text (exact round trips).

Formats (matrices as lists of rows)::

    {"type": "zonotope", "center": [...], "generators": [[row], ...]}
    {"type": "constrained_zonotope", "center", "generators", "A", "b"}
    {"type": "hpolytope", "H": [[row], ...], "h": [...]}

``from_dict`` also accepts ``{"type": "box", "lo": [...], "hi": [...]}`` and
returns a box Zonotope. Floats are written with ``repr`` precision by the
``json`` module, so ``from_json(to_json(S))`` reproduces every array bit for bit.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .errors import ValidationError
from .sets import ConstrainedZonotope, ConvexSet, HPolytope, Zonotope

__all__ = ["to_dict", "from_dict", "to_json", "from_json", "SET_TYPES"]

SET_TYPES = ("zonotope", "constrained_zonotope", "hpolytope", "box")


def _rows(M: np.ndarray) -> list:
    return [list(map(float, r)) for r in M]


def to_dict(S: ConvexSet) -> dict:
    """JSON-ready dict of S.

    >>> to_dict(Zonotope([1.0], [[2.0]]))
    {'type': 'zonotope', 'center': [1.0], 'generators': [[2.0]]}
    """
    if isinstance(S, Zonotope):
        return {"type": "zonotope", "center": list(map(float, S.center)), "generators": _rows(S.generators)}
    if isinstance(S, ConstrainedZonotope):
        return {"type": "constrained_zonotope", "center": list(map(float, S.center)),
                "generators": _rows(S.generators), "A": _rows(S.A), "b": list(map(float, S.b))}
    if isinstance(S, HPolytope):
        return {"type": "hpolytope", "H": _rows(S.H), "h": list(map(float, S.h)), "dim": S.dim}
    raise TypeError(f"to_dict: expected a zonoset set, got {type(S).__name__}")


def _matrix(d: dict, key: str, path: str, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    if key not in d:
        raise ValidationError(f"{path}: missing field '{key}'")
    v = d[key]
    if not isinstance(v, list) or any(not isinstance(r, list) for r in v):
        raise ValidationError(f"{path}.{key}: must be a list of rows (lists of numbers)")
    if len(v) == 0:
        return np.zeros((0 if rows is None else rows, 0 if cols is None else cols))
    lens = {len(r) for r in v}
    if len(lens) != 1:
        raise ValidationError(f"{path}.{key}: rows have different lengths {sorted(lens)}")
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise ValidationError(f"{path}.{key}: entries must be numbers") from None
    if rows is not None and a.shape[0] == 0:
        a = np.zeros((rows, 0))
    return a


def _vector(d: dict, key: str, path: str) -> np.ndarray:
    if key not in d:
        raise ValidationError(f"{path}: missing field '{key}'")
    v = d[key]
    if not isinstance(v, list) or any(isinstance(x, (list, dict, str, bool)) or x is None for x in v):
        raise ValidationError(f"{path}.{key}: must be a list of numbers")
    return np.array(v, dtype=float)


def from_dict(d: Any, *, path: str = "$") -> ConvexSet:
    """Set from its dict; errors name the JSON path of the offending field.

    >>> from_dict({"type": "box", "lo": [0, 0], "hi": [1, 2]})
    Zonotope(dim=2, n_gens=2)
    """
    if not isinstance(d, dict):
        raise ValidationError(f"{path}: a set must be a JSON object, got {type(d).__name__}")
    t = d.get("type")
    try:
        if t == "zonotope":
            c = _vector(d, "center", path)
            return Zonotope(c, _matrix(d, "generators", path, rows=c.shape[0]))
        if t == "constrained_zonotope":
            c = _vector(d, "center", path)
            G = _matrix(d, "generators", path, rows=c.shape[0])
            return ConstrainedZonotope(c, G, _matrix(d, "A", path, cols=G.shape[1]), _vector(d, "b", path))
        if t == "hpolytope":
            H = _matrix(d, "H", path)
            dim = d.get("dim")
            return HPolytope(H, _vector(d, "h", path), dim=dim if isinstance(dim, int) else None)
        if t == "box":
            return Zonotope.from_box(_vector(d, "lo", path), _vector(d, "hi", path))
    except ValidationError as exc:
        msg = str(exc)
        raise ValidationError(msg if msg.startswith(path) else f"{path}: {msg}") from None
    raise ValidationError(f"{path}.type: must be one of {list(SET_TYPES)}, got {t!r}")


def to_json(S: ConvexSet, **kwargs: Any) -> str:
    """JSON text of S (keyword arguments go to ``json.dumps``)."""
    return json.dumps(to_dict(S), **kwargs)


def from_json(text: str) -> ConvexSet:
    """Set from JSON text; malformed JSON raises ValidationError with line and column."""
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValidationError(f"malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    return from_dict(d)
