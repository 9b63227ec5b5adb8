"""Atomic file writes: a temporary file in the target folder, then ``os.replace``.

A failed write leaves no partial file and keeps an existing one unchanged. New files get
the usual permissions (``0o666`` minus the umask); an overwritten file keeps its mode.
"""

from __future__ import annotations

import io
import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["write_bytes_atomic", "write_text_atomic", "write_json_atomic", "save_figure_atomic"]


def _mode_for(path: Path) -> int:
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def write_bytes_atomic(path: Any, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"{path}: the folder {folder} does not exist")
    mode = _mode_for(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_text_atomic(path: Any, text: str) -> None:
    """Atomic text write (UTF-8)."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: Any, doc: Any) -> None:
    """Atomic JSON write (indented, no NaN); the document is serialised before anything is written."""
    write_text_atomic(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def save_figure_atomic(fig: Any, path: Any, **kwargs: Any) -> None:
    """Render a matplotlib figure in memory and write it atomically (format from the suffix)."""
    buf = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buf, format=fmt, **kwargs)
    write_bytes_atomic(path, buf.getvalue())
