"""The ``zonoset`` command line (argparse shell: JSON in -> public API -> JSON out; no maths here).

Exit codes: 0 success, 2 user error (bad file, bad JSON, bad dimensions, infeasible
design), 3 solver failure, 4 non-convergence. Errors print one line to stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from . import __version__
from .errors import NotConvergedError, SolverError, ZonosetError

EXIT_USER, EXIT_SOLVER, EXIT_NOT_CONVERGED = 2, 3, 4


def _cmd_demo(args: argparse.Namespace) -> int:
    from ._demo import run_demo

    out = run_demo(Path(args.out))
    print(out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="zonoset", description="Sound set computations and tube MPC.")
    p.add_argument("--version", action="version", version=f"zonoset {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="compute and plot a few sets", description="Compute and plot a few sets.",
                       epilog="example: zonoset demo --out demo_out")
    d.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    d.set_defaults(func=_cmd_demo)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``zonoset`` command."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except NotConvergedError as exc:
        print(f"zonoset: error: {exc}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except SolverError as exc:
        print(f"zonoset: solver error: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    except (ZonosetError, ValueError, OSError) as exc:
        print(f"zonoset: error: {exc}", file=sys.stderr)
        return EXIT_USER


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
