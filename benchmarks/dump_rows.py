"""Every shipped scenario's rows and traces, written exactly (floats as their repr), so that
two versions of the code can be compared bit for bit.

python benchmarks/dump_rows.py OUT.json [--fmu] [--only boo_gf1 sham ...]
python benchmarks/dump_rows.py --compare A.json B.json

Scenarios with an [urethra] or [inflow] table run through the FMU (from the cache), the rest
in-process, or through the FMU with ``--fmu``. Run it with PYTHONPATH at each checkout (for
the old one a copy made with ``git archive``) and compare the two files: ``--compare`` prints
the first differing value of each scenario and exits with 1 if any differs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def dump(out: Path, through_fmu: bool, only: list[str]) -> None:
    from cmmg_fmu import scenario
    from cmmg_fmu.cosim import fmu_cache
    from cmmg_fmu.gr import master

    results = {}
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        if path.name.startswith(".") or (only and path.stem not in only):  # a benchmark's copy
            continue
        sc = scenario.load(path)
        coupled = sc.urethra is not None or sc.inflow is not None
        if coupled or through_fmu:
            result = master.run(sc, fmu_cache.fmus_for_scenario(sc))
        else:
            result = master.run(sc, None, host="in-process")
        results[path.stem] = {
            "rows": result.rows,
            "traces": {repr(day): trace for day, trace in result.traces.items()},
        }
        print(f"{path.stem}: {len(result.rows)} rows", file=sys.stderr, flush=True)
    out.write_text(json.dumps(results, allow_nan=True))


def first_difference(a, b, where: str = "") -> str | None:
    """Where ``a`` and ``b`` first differ (floats compared with ==, NaN equal to NaN)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if list(a) != list(b):
            return f"{where}: keys {sorted(set(a) ^ set(b))} differ"
        for key in a:
            found = first_difference(a[key], b[key], f"{where}.{key}")
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{where}: {len(a)} against {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = first_difference(x, y, f"{where}[{i}]")
            if found:
                return found
        return None
    same = a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)
    return None if same and type(a) is type(b) else f"{where}: {a!r} against {b!r}"


def compare(a_path: Path, b_path: Path) -> int:
    a, b = json.loads(a_path.read_text()), json.loads(b_path.read_text())
    failed = 0
    for name in sorted(set(a) | set(b)):
        if name not in a or name not in b:
            print(f"{name}: only in {a_path if name in a else b_path}")
            failed += 1
            continue
        found = first_difference(a[name], b[name], name)
        failed += found is not None
        print(found or f"{name}: {len(a[name]['rows'])} rows, bit-identical")
    return 1 if failed else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, help="the JSON file to write")
    parser.add_argument("--fmu", action="store_true", help="every scenario through the FMU")
    parser.add_argument("--only", nargs="*", default=[], help="scenario names (default: all)")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"))
    args = parser.parse_args()
    if args.compare:
        raise SystemExit(compare(*args.compare))
    if args.out is None:
        parser.error("give OUT.json or --compare A B")
    dump(args.out, args.fmu, args.only)


if __name__ == "__main__":
    main()
