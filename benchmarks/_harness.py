"""A tiny timing harness: adaptive repeats, robust statistics, machine info, atomic JSON, markdown."""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import tempfile
import time
from typing import Any, Callable, Iterable, Sequence

import numpy as np

__all__ = ["measure", "machine_info", "write_json", "markdown_table", "fmt_time", "verdict",
           "Progress", "MIN_TIME", "MIN_REPEATS"]

#: Stop repeating once the measured runs add up to this many seconds (and MIN_REPEATS are done).
MIN_TIME = 0.2
#: Never fewer timed runs than this.
MIN_REPEATS = 5

Progress = Callable[[str], None]


def measure(fn: Callable[[], Any], repeats: int = 200, warmup: int = 1, *,
            min_time: float = MIN_TIME, min_repeats: int = MIN_REPEATS) -> dict:
    """Time ``fn()`` with :func:`time.perf_counter`; return statistics in seconds.

    ``warmup`` untimed calls first; then timed calls until their total is at
    least ``min_time`` seconds or ``repeats`` calls were made, but never fewer
    than ``min_repeats`` (so a 1 s case runs ``min_repeats`` times and a 1 µs
    case ``repeats`` times). Returns ``dict(median, p99, max, mean, n)``.
    """
    for _ in range(max(0, int(warmup))):
        fn()
    times: list[float] = []
    total = 0.0
    repeats = max(int(repeats), int(min_repeats))
    while len(times) < repeats and (total < min_time or len(times) < min_repeats):
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        times.append(dt)
        total += dt
    a = np.asarray(times)
    return {
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "mean": float(a.mean()),
        "n": int(a.size),
    }


def _version(dist: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _blas_info() -> dict:
    """numpy's BLAS/LAPACK libraries (numpy >= 2 exposes them through show_config(mode='dicts'))."""
    try:
        cfg = np.show_config(mode="dicts")  # type: ignore[call-arg]
    except TypeError:  # numpy < 1.26
        return {}
    except Exception:  # pragma: no cover - best effort only
        return {}
    if not isinstance(cfg, dict):
        return {}
    deps = cfg.get("Build Dependencies", {})
    out = {}
    for key in ("blas", "lapack"):
        d = deps.get(key, {})
        if d:
            out[key] = {k: d.get(k) for k in ("name", "version") if d.get(k)}
    return out


def machine_info() -> dict:
    """Platform, Python, CPU count and the versions of the numerical packages."""
    info = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
        "cpu_count": os.cpu_count(),
        "packages": {d: _version(d) for d in ("zonoset", "numpy", "scipy", "highspy", "clarabel", "daqp",
                                              "matplotlib")},
        "blas": _blas_info(),
    }
    try:
        info["cpu_affinity"] = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on every platform
        pass
    return info


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else str(v)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def write_json(path: str | os.PathLike, payload: Any) -> None:
    """Write ``payload`` as JSON atomically: a temporary file in the same folder, then os.replace."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(_jsonable(payload), f, indent=2, allow_nan=False)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def fmt_time(t: Any) -> str:
    """Seconds as a short human string (µs / ms / s)."""
    if t is None or (isinstance(t, float) and math.isnan(t)):
        return "-"
    t = float(t)
    if t < 1e-3:
        return f"{t * 1e6:.1f} µs"
    if t < 1.0:
        return f"{t * 1e3:.2f} ms"
    return f"{t:.2f} s"


def verdict(value: float, target: float | None) -> str:
    """``PASS`` when value < target, ``FAIL`` otherwise, empty without a target."""
    if target is None:
        return ""
    return "PASS" if value < target else "FAIL"


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if v == 0:
            return "0"
        if abs(v) >= 1e4 or abs(v) < 1e-3:
            return f"{v:.3g}"
        return f"{v:.4g}"
    return str(v).replace("|", "\\|")


def markdown_table(rows: Iterable[dict], columns: Sequence[str | tuple[str, str]]) -> str:
    """A GitHub markdown table; a column is a key or a ``(key, header)`` pair.

    Keys ending in ``_t`` hold seconds and are printed with :func:`fmt_time`.

    >>> print(markdown_table([{"a": 1, "b_t": 0.002}], ["a", ("b_t", "time")]))
    | a | time |
    |---|---|
    | 1 | 2.00 ms |
    """
    cols = [(c, c) if isinstance(c, str) else (c[0], c[1]) for c in columns]
    lines = ["| " + " | ".join(h for _, h in cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        cells = []
        for key, _ in cols:
            v = r.get(key)
            cells.append(fmt_time(v) if key.endswith("_t") and v is not None else _cell(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
