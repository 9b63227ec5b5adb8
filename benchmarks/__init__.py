"""zonoset benchmark suites (not installed; run from the repo root: ``python -m benchmarks``).

Each suite module (``bench_sets``, ``bench_rpi``, ...) exposes
``run(quick: bool, progress) -> list[dict]`` returning one row per measured
case, and ``TABLES`` (table name -> columns) used to print them.
"""
