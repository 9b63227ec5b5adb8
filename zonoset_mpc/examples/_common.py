"""Atomic file writes shared by the examples and the CLI: temporary file in the same folder, then rename."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["write_text_atomic", "write_json_atomic", "write_bytes_atomic"]


def write_bytes_atomic(path: Any, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a failure leaves no partial file and keeps an existing one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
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
    """Atomic JSON write (indented); the document is serialised fully before anything is written."""
    write_text_atomic(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
