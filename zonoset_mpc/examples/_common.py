"""Atomic writes for the examples (re-exported from :mod:`zonoset.atomic`)."""

from zonoset.atomic import save_figure_atomic, write_bytes_atomic, write_json_atomic, write_text_atomic

__all__ = ["write_text_atomic", "write_json_atomic", "write_bytes_atomic", "save_figure_atomic"]
