"""The tube JSON format ``zonoset.tube/1`` and the system-description format read by ``zonoset tube``.

System file::

    {"A": [[...]], "B": [[...]], "dt": 0.2, "Q": [[...]], "R": [[...]], "horizon": 10,
     "K": optional, "state_constraints": SET, "input_constraints": SET, "disturbance": SET}

Tube file: see docs/formats.md.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

import zonoset as zs
from zonoset import ValidationError
from zonoset.io import from_dict, to_dict

from .system import LinearSystem
from .tube import TubeDesign, design_tube

__all__ = ["design_from_system_dict", "tube_to_dict", "load_tube", "LoadedTube", "REPS"]

REPS = ("hrep", "grep")


def _mat(d: dict, key: str, *, required: bool = True) -> np.ndarray | None:
    if key not in d:
        if required:
            raise ValidationError(f"$: missing field '{key}'")
        return None
    try:
        a = np.array(d[key], dtype=float)
    except (TypeError, ValueError):
        raise ValidationError(f"$.{key}: must be a matrix (list of rows of numbers)") from None
    if a.ndim != 2:
        raise ValidationError(f"$.{key}: must be a matrix (list of rows), got an array of {a.ndim} dimensions")
    return a


def design_from_system_dict(d: Any, *, epsilon: float | None = None, max_order: float | None = None) -> TubeDesign:
    """Read a system description and design the tube (:func:`zonoset_mpc.design_tube`)."""
    if not isinstance(d, dict):
        raise ValidationError("$: the system description must be a JSON object")
    A, B, Q, R = (_mat(d, k) for k in ("A", "B", "Q", "R"))
    K = _mat(d, "K", required=False)
    for key in ("horizon", "state_constraints", "input_constraints", "disturbance"):
        if key not in d:
            raise ValidationError(f"$: missing field '{key}'")
    if not isinstance(d["horizon"], int) or isinstance(d["horizon"], bool):
        raise ValidationError("$.horizon: must be an integer")
    try:
        system = LinearSystem(A, B, d.get("dt"))
    except ValidationError as exc:
        raise ValidationError(f"$.A/$.B: {exc}") from None
    X = from_dict(d["state_constraints"], path="$.state_constraints")
    U = from_dict(d["input_constraints"], path="$.input_constraints")
    W = from_dict(d["disturbance"], path="$.disturbance")
    eps = float(d.get("epsilon", 1e-3)) if epsilon is None else epsilon
    return design_tube(system, X, U, W, Q, R, d["horizon"], K=K, epsilon=eps, max_order=max_order)


def tube_to_dict(design: TubeDesign, reps: tuple[str, ...] = REPS, meta: dict | None = None) -> dict:
    """The ``zonoset.tube/1`` dict of a design (sets in the core dict format)."""
    for r in reps:
        if r not in REPS:
            raise ValidationError(f"rep must be one of {REPS}, got {r!r}")
    c = design.tube.certificate
    mv = c.max_violation
    tight = {}
    for name, h, g in (("state", design.X_tight, design.X_tight_grep), ("input", design.U_tight, design.U_tight_grep)):
        entry = {}
        if "hrep" in reps:
            entry["hrep"] = to_dict(h)
        if "grep" in reps:
            entry["grep"] = None if g is None else to_dict(g)
        tight[name] = entry
    return {
        "schema": "zonoset.tube/1",
        "zonoset_version": zs.__version__,
        "system": {"A": design.system.A.tolist(), "B": design.system.B.tolist(), "dt": design.system.dt},
        "K": design.K.tolist(),
        "epsilon": design.tube.epsilon,
        "s": design.tube.s,
        "alpha": design.tube.alpha,
        "tube": to_dict(design.gamma),
        "certificate": {"rpi_verified": bool(c.rpi_verified), "method": c.method,
                        "max_violation": None if not np.isfinite(mv) else float(mv)},
        "tightened": tight,
        "terminal": None if design.terminal is None else to_dict(design.terminal),
        "meta": {"achieved_epsilon": design.tube.achieved_epsilon, "M_s": design.tube.M_s,
                 "horizon": design.horizon, "sign_convention": "u = v - K (x - xi)", **(meta or {})},
    }


class LoadedTube(dict):
    """A tube file read back: the dict, with the sets as zonoset objects under the same keys."""


def load_tube(source: Any) -> LoadedTube:
    """Read a tube file (path, JSON text or dict), validate it, and return zonoset objects.

    Keys: ``A``, ``B``, ``dt``, ``K`` (arrays), ``tube``, ``terminal`` (sets or None),
    ``X_tight`` / ``U_tight`` (HPolytope), ``X_tight_grep`` / ``U_tight_grep`` (CZ or None),
    ``epsilon``, ``s``, ``alpha``, ``certificate``, ``meta``.
    """
    from zonoset.schema import validate_document

    if isinstance(source, dict):
        doc = source
    else:
        text = source
        if not str(source).lstrip().startswith("{"):
            with open(source, encoding="utf-8") as f:
                text = f.read()
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValidationError(f"malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    validate_document(doc, "tube")
    t = doc["tightened"]
    out = LoadedTube(
        A=np.array(doc["system"]["A"], float), B=np.array(doc["system"]["B"], float), dt=doc["system"]["dt"],
        K=np.array(doc["K"], float), epsilon=doc["epsilon"], s=doc["s"], alpha=doc["alpha"],
        tube=from_dict(doc["tube"], path="$.tube"),
        terminal=None if doc["terminal"] is None else from_dict(doc["terminal"], path="$.terminal"),
        certificate=doc["certificate"], meta=doc["meta"],
    )
    for name, key in (("state", "X_tight"), ("input", "U_tight")):
        e = t[name]
        out[key] = from_dict(e["hrep"], path=f"$.tightened.{name}.hrep") if "hrep" in e else None
        g = e.get("grep")
        out[key + "_grep"] = None if g is None else from_dict(g, path=f"$.tightened.{name}.grep")
    return out
