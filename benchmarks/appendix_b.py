"""Appendix B's calibration rate by rate against its targets (docs/model.md, decision 67):
boo_gf1 with the rates per month (T = 30 d) and beta_m, alpha_m, alpha_c set as in each row,
everything else as shipped, 29 days after the obstruction.

python benchmarks/appendix_b.py [--jobs 4] [--write-docs]

--write-docs puts the table into docs/model.md (between the appendix-b markers).
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from functools import partial
from pathlib import Path

from cmmg_fmu import scenario
from cmmg_fmu.gr import master
from cmmg_fmu.results.report import restored_day, void_at
from cmmg_fmu.studies import gr_calibration as g
from cmmg_fmu.studies import gr_convergence as gc
from fmu_build import build_fmu

ROOT = Path(__file__).resolve().parents[1]
BETA_FIT = 4.59633  # per month: brentq of beta_m on the restoration day 14 (Table 6's others)
#: (beta_m, alpha_m, alpha_c) per month: Table 6, beta_m fitted, then alpha_m and alpha_c moved
CASES = (
    (5.0, 40.0, 3.6),
    (BETA_FIT, 40.0, 3.6),
    (BETA_FIT, 400.0, 3.6),
    (BETA_FIT, 2500.0, 3.6),
    (BETA_FIT, 5000.0, 3.6),
    (BETA_FIT, 2500.0, 2.4),
    (BETA_FIT, 2500.0, 2.8),
    (BETA_FIT, 2500.0, 2.9),
    (BETA_FIT, 2500.0, 3.0),
    (BETA_FIT, 2500.0, 3.1),
    (BETA_FIT, 2500.0, 3.2),
)


def rows_for(sc, case: tuple[float, float, float], fmu) -> list[dict]:
    beta_m, alpha_m, alpha_c = case
    run = replace(sc, time_unit_days=30.0, beta_m=beta_m, alpha_m=alpha_m, alpha_c=alpha_c,
                  days=29.0, trace_days=[], figures=False)  # fmt: skip
    return master.run(run, fmu).rows


def markdown(results: dict[tuple, list[dict]]) -> str:
    head = (
        "| beta_m | alpha_m | alpha_c | restored (d) | leak's lambda_m by day 7 | "
        "R_F when restored (mm) | duration, 4 wk (s) |\n"
        "| --- | --- | --- | --- | --- | --- | --- |\n"
    )
    body = ""
    for case in CASES:
        rows = results[case]
        body += (
            f"| {case[0]:g} | {case[1]:g} | {case[2]:g} | {restored_day(rows):.4g} | "
            f"{g.leak_stretch(rows):.4f} | {g.restored_radius(rows):.4g} | "
            f"{void_at(rows, 28.0, since=0.0)['void_duration_s']:.4g} |\n"
        )
    return head + body


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=4)
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    sc = scenario.load(ROOT / "scenarios" / "boo_gf1.toml")
    with tempfile.TemporaryDirectory(prefix="cmmg_appendix_b_") as tmp:
        fmu = build_fmu(Path(tmp))
        jobs = [("case", c, partial(rows_for, sc, c, fmu)) for c in CASES]
        rows = gc.run_all(jobs, args.jobs)
    table = markdown({c: rows["case", c] for c in CASES})
    print(table)
    if args.write_docs:
        gc.replace_block(ROOT / "docs" / "model.md", "appendix-b", table)


if __name__ == "__main__":
    main()
