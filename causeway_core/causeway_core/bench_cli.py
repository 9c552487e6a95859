"""``causeway bench NAME [args]``: run ``bench/NAME.py``'s ``main(argv)`` (benchmarks live in bench/)."""

from __future__ import annotations

import importlib.util
import sys

from causeway_core.paths import REPO_ROOT

BENCH = REPO_ROOT / "bench"


def main(argv: list[str]) -> int:
    names = sorted(p.stem for p in BENCH.glob("*.py") if not p.stem.startswith("_"))
    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: causeway bench NAME [args]; NAME in {names}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in names:
        print(f"causeway bench: no benchmark {name!r}; choose from {names}", file=sys.stderr)
        return 2
    spec = importlib.util.spec_from_file_location(f"causeway_bench_{name}", BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return int(module.main(rest) or 0)
