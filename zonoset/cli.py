"""The ``zonoset`` command line (argparse shell: JSON in -> public API -> JSON out; no maths here).

Exit codes: 0 success; 2 user error (missing file, malformed JSON, schema
violation, wrong dimensions, non-Schur closed loop, infeasible tightening);
3 solver failure; 4 non-convergence. Errors print one line to stderr, never a
traceback. Outputs are written atomically (temporary file, then rename).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from . import __version__
from .atomic import write_json_atomic
from .errors import NotConvergedError, SolverError, ValidationError, ZonosetError

EXIT_USER, EXIT_SOLVER, EXIT_NOT_CONVERGED = 2, 3, 4


class UserError(Exception):
    """A user mistake reported as one line with exit code 2."""


def _progress(msg: str) -> None:
    print(f"[zonoset] {msg}", file=sys.stderr, flush=True)


def _read_json(path: str) -> Any:
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{path}: no such file")
    def no_constant(name: str) -> Any:
        raise UserError(f"{path}: {name} is not valid JSON (numbers must be finite)")

    try:
        return json.loads(p.read_text(encoding="utf-8"), parse_constant=no_constant)
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a UTF-8 text file") from None


def _cmd_tube(args: argparse.Namespace) -> int:
    from zonoset_mpc.tube_io import design_from_system_dict, tube_to_dict

    doc = _read_json(args.system)
    reps = tuple(r.strip() for r in args.rep.split(",") if r.strip())
    if not reps:
        raise UserError("--rep: give hrep, grep or hrep,grep")
    for r in reps:
        if r not in ("hrep", "grep"):
            raise UserError(f"--rep: unknown representation {r!r}; use hrep, grep or hrep,grep")
    design = design_from_system_dict(doc, epsilon=args.epsilon, max_order=args.max_order)
    out = tube_to_dict(design, reps, meta={"source": str(args.system)})
    if args.output:
        write_json_atomic(args.output, out)
        _progress(f"wrote {args.output}")
    else:
        print(json.dumps(out, indent=1))
    return 0


def _cmd_example(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if args.name == "double-integrator":
        from zonoset_mpc.examples.double_integrator import run_double_integrator_example

        run_double_integrator_example(out, progress=_progress)
    elif args.name == "hexacopter":
        from zonoset_mpc.models.hexacopter import run_hexacopter_example

        out.mkdir(parents=True, exist_ok=True)
        run_hexacopter_example(out, quick=args.quick, progress=_progress)
    elif args.name == "quadrotor":
        from zonoset_mpc.models.quadrotor import run_quadrotor_example

        out.mkdir(parents=True, exist_ok=True)
        run_quadrotor_example(out, quick=args.quick, progress=_progress)
    else:  # pragma: no cover - argparse restricts the choices
        raise UserError(f"unknown example {args.name!r}")
    _progress(f"results in {out}/ (results.json, results.md, *.png)")
    print(out / "results.md")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from .schema import validate_document

    kind = validate_document(_read_json(args.file))
    print(f"{args.file}: valid zonoset.{kind}/1")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from .io import from_dict
    from .schema import validate_document

    doc = _read_json(args.file)
    kind = validate_document(doc)
    try:
        dims = tuple(int(v) for v in args.dims.split(","))
    except ValueError:
        raise UserError(f"--dims: expected two integers like 0,1, got {args.dims!r}") from None
    if len(dims) != 2:
        raise UserError(f"--dims: expected two integers like 0,1, got {args.dims!r}")
    sets = []
    if kind == "tube":
        sets.append(("Γ (tube)", from_dict(doc["tube"], path="$.tube")))
        st = doc["tightened"]["state"]
        if "hrep" in st:
            sets.append(("X ⊖ Γ", from_dict(st["hrep"], path="$.tightened.state.hrep")))
        if doc.get("terminal") is not None:
            sets.append(("terminal", from_dict(doc["terminal"], path="$.terminal")))
    else:
        sets.append((Path(args.file).stem, from_dict(doc)))
    for _, S in sets:
        if S.dim < 2 or max(dims) >= S.dim:
            raise UserError(f"--dims {args.dims}: the set has dimension {S.dim}")
    from ._plot_cli import draw_sets

    out = args.output or str(Path(args.file).with_suffix(".png"))
    draw_sets(sets, dims, out)
    _progress(f"wrote {out}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    if Path("benchmarks", "__main__.py").is_file() and str(Path.cwd()) not in sys.path:
        sys.path.insert(0, str(Path.cwd()))
    try:
        from benchmarks.__main__ import main as bench_main
    except ImportError:
        raise UserError("the benchmark suite lives in the source tree: run 'zonoset bench' from the root of a "
                        "zonoset checkout (the folder holding benchmarks/)") from None
    argv = ["--out", args.out] + (["--quick"] if args.quick else [])
    return int(bench_main(argv))


def _cmd_demo(args: argparse.Namespace) -> int:
    from ._demo import run_demo

    print(run_demo(Path(args.out)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (every subcommand has --help with an example)."""
    p = argparse.ArgumentParser(prog="zonoset", description="Sound set computations and tube MPC.",
                                epilog="example: zonoset example double-integrator --out results")
    p.add_argument("--version", action="version", version=f"zonoset {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def add(name: str, helptext: str, example: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=helptext, description=helptext, epilog=f"example: {example}",
                              formatter_class=argparse.RawDescriptionHelpFormatter)

    t = add("tube", "design a tube (ε-mRPI set, tightened sets, terminal set) and write the tube JSON",
            "zonoset tube system.json -o tube.json --epsilon 1e-4 --rep hrep,grep")
    t.add_argument("system", help="system description JSON (see docs/formats.md)")
    t.add_argument("-o", "--output", help="output tube JSON (default: stdout)")
    t.add_argument("--epsilon", type=float, default=None, help="ε of the ε-mRPI outer set (default 1e-3)")
    t.add_argument("--max-order", type=float, default=None, help="reduce Γ to this order (outer, re-certified)")
    t.add_argument("--rep", default="hrep,grep", help="representations of the tightened sets (hrep,grep)")
    t.set_defaults(func=_cmd_tube)

    e = add("example", "run a worked example and write results.json, results.md and plots",
            "zonoset example hexacopter --out results")
    e.add_argument("name", choices=["double-integrator", "hexacopter", "quadrotor"])
    e.add_argument("--quick", action="store_true", help="shorter runs (seconds), for smoke tests")
    e.add_argument("--out", default="results", help="output directory (default: results)")
    e.set_defaults(func=_cmd_example)

    b = add("bench", "run the benchmark suite (G-rep vs H-rep MPC timing, set operations, RPI)",
            "zonoset bench --quick --out bench_out")
    b.add_argument("--quick", action="store_true", help="small sizes, few repeats")
    b.add_argument("--out", default="bench_out", help="output directory (default: bench_out)")
    b.set_defaults(func=_cmd_bench)

    pl = add("plot", "draw the sets of a set or tube JSON file", "zonoset plot tube.json -o tube.png --dims 0,1")
    pl.add_argument("file")
    pl.add_argument("-o", "--output", help="PNG file (default: FILE.png)")
    pl.add_argument("--dims", default="0,1", help="two coordinates to project on (default 0,1)")
    pl.set_defaults(func=_cmd_plot)

    v = add("validate", "check a set or tube JSON file against the shipped JSON schema", "zonoset validate tube.json")
    v.add_argument("file")
    v.set_defaults(func=_cmd_validate)

    d = add("demo", "compute and plot a few sets", "zonoset demo --out demo_out")
    d.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    d.set_defaults(func=_cmd_demo)
    return p


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``zonoset`` command; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except NotConvergedError as exc:
        print(f"zonoset: not converged: {_one_line(exc)}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except SolverError as exc:
        print(f"zonoset: solver error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_SOLVER
    except (UserError, ZonosetError, ValidationError, ValueError, OSError) as exc:
        print(f"zonoset: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER
    except KeyboardInterrupt:
        print("zonoset: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
