"""The small scenario files tests write, built in one place: every scenario needs the same
[growth] block (GF1 with Table 6's rates and the fitted time unit, decision 20), and the
obstructed ones Table 6's P_c^BOO with the fitted alpha_BOO (decision 21)."""

from __future__ import annotations

from pathlib import Path

GROWTH_GF1 = """[growth]
law = "GF1"
alpha_c = 3.6
alpha_m = 40.0
beta_m = 5.0
time_unit_days = 33.41
"""
OBSTRUCTION_BOO = """[obstruction]
P_c = 8487.0
alpha = 8.904e9
"""


def scenario_text(
    name: str,
    *,
    sham_days: float,
    days: float,
    parameter_set: str = "sham",
    obstructed: bool = True,
    tables: str = "",
    trace_days: str = "[]",
    extra: str = "",
) -> str:
    """A scenario file: ``tables`` (whole TOML tables, e.g. [inflow]) go before [growth],
    ``extra`` after [output]."""
    return (
        f'name = "{name}"\nparameter_set = "{parameter_set}"\n'
        f"[protocol]\nsham_days = {sham_days}\ndays = {days}\n"
        + (OBSTRUCTION_BOO if obstructed else "")
        + tables
        + GROWTH_GF1
        + f"[output]\ntrace_days = {trace_days}\nfigures = false\n"
        + extra
    )


def write_scenario(path: Path, pset: str = "sham", days: float = 2.0, extra: str = "") -> Path:
    """A short obstructed run: one sham day, then ``days`` after the obstruction."""
    path.write_text(
        scenario_text("short", sham_days=1.0, days=days, parameter_set=pset, extra=extra)
    )
    return path


def checkpoint_rows(checkpoint: Path) -> list[dict]:
    """The rows a checkpoint holds (in its rows file)."""
    from cmmg_fmu.gr import master

    return master.read_checkpoint(checkpoint)["rows"]


def rewrite_checkpoint_rows(checkpoint: Path, rows: list[dict]) -> None:
    """Replace a checkpoint's rows with ``rows``, its checksums made to match: an edit that
    the checkpoint accepts (the rows file is named by its count, length and SHA-256)."""
    import hashlib
    import json

    from cmmg_fmu.gr import master

    text = b"".join(json.dumps(row).encode("utf-8") + b"\n" for row in rows)
    master.rows_path(checkpoint).write_bytes(text)
    data = json.loads(checkpoint.read_text())
    data["rows_file"] = {
        "count": len(rows), "bytes": len(text), "sha256": hashlib.sha256(text).hexdigest()
    }  # fmt: skip
    data["checksum"] = master.checkpoint_checksum(data)
    checkpoint.write_text(json.dumps(data))
