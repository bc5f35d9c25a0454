"""Every code block of the README and docs/ runs as written, or says why not.

Each fenced block is one of:
* run here, as written, in a fresh folder that holds the checkout's examples/, scenarios/
  and tests/ (the pages' commands are given from the checkout's root), by the runner RUN
  names for it;
* the output of a command, below ``<!-- output: CMD -->`` (tests/test_docs_outputs.py), or the
  text a run block above it prints, below ``<!-- printed -->`` (checked by that block's runner);
* docs/cli.md's help texts (generated, tests/test_docs_site.py);
* an excerpt, below ``<!-- excerpt: why -->``, listed by name in EXCERPTS.

A block that is none of these fails test_every_block_is_run_or_labelled: nothing is skipped by
accident.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"(?:<!-- (?P<label>[^\n]*?) -->\n)?```(?P<lang>\w+)\n(?P<body>.*?)\n```", re.S)


def blocks() -> dict[str, tuple[str, str, str]]:
    """name -> (label, language, body) of every fenced block; the name is the page and the
    start of the block's first line (" (2)" after it for a second block that starts alike)."""
    found = {}
    for page in PAGES:
        for m in BLOCK.finditer(page.read_text()):
            name = f"{page.name}: {m['body'].splitlines()[0].strip()[:48].rstrip()}"
            while name in found:  # two blocks that start alike: the second is "... (2)"
                name += " (2)"
            found[name] = (m["label"] or "", m["lang"], m["body"])
    return found


BLOCKS = blocks()

#: Blocks that are not run, by name, with the reason their label gives.
EXCERPTS = {
    "README.md: pip install . && cmmg run scenarios/boo_gf1.toml",
    "index.md: pip install . && cmmg run scenarios/boo_gf1.toml",
    "quickstart.md: pip install . && cmmg run scenarios/boo_gf1.toml",
    "quickstart.md: cmmg run: stopped by SIGINT; the last checkpoint",
    "cosimulation.md: bladder.setBoolean([b[\"external_outlet\"]], [True",
    "calibration.md: cmmg calibrate-gr scenarios/boo_gf1.toml --data",
    "calibration.md: round 1: time unit 33.191 d, P_c^BOO 7843.0 Pa,",
    "engines.md: PYTHONPATH=. python benchmarks/engines.py --repe",
    "fmi.md: export LD_LIBRARY_PATH=/opt/python3.11/lib     #",
    "sweeps.md: cmmg sweep scenarios/sweeps/boo_sobol.toml --out",
    "sweeps.md: cmmg sweep scenarios/sweeps/boo_sobol.toml --out (2)",
    "sweeps.md: from dask_jobqueue import SLURMCluster",
    "sweeps.md: name = \"boo_sobol\"",
    "engines.md: PYTHONPATH=. python benchmarks/fmi3.py",
    "fmi.md: slave.instantiate(earlyReturnAllowed=True)",
    "performance.md: python benchmarks/kernel.py --repeats 3 --base D",
    "performance.md: boo_gf1, in-process G&R run, medians of 3 (CPU =",
    "quickstart.md: traces = pandas.read_csv(\"results/boo_gf1/traces",
    "ssp.md: pytest -n 0 tests/test_ssp_readers.py -q",
    "sweeps.md: dask scheduler --interface ib0 --port 8786 --das",
    "sweeps.md: dask scheduler --host 127.0.0.1 --port 8786 --da",
}  # fmt: skip


@pytest.fixture
def checkout_like(tmp_path) -> Path:
    """A fresh folder in which the pages' relative paths (examples/, scenarios/, tests/) hold."""
    for name in ("examples", "scenarios", "tests"):
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def shell(script: str, cwd: Path, timeout: float = 1200) -> str:
    """``script`` in bash -e in ``cwd`` (cmmg and python of this checkout); its stdout."""
    env = os.environ | {"PYTHONPATH": str(ROOT), "PATH": f"{Path(sys.executable).parent}:"
                        + os.environ["PATH"]}  # fmt: skip
    # the page's `cmmg` and `python`: this checkout's, in this interpreter
    functions = f'cmmg() {{ "{sys.executable}" -m cmmg_fmu.cli "$@"; }}\n'
    functions += f'python() {{ "{sys.executable}" "$@"; }}\n'
    done = subprocess.run(
        ["bash", "-e", "-c", functions + script],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def python(code: str, cwd: Path, timeout: float = 1200) -> str:
    """``code`` as a script in a fresh interpreter in ``cwd``; its stdout."""
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=timeout,
        env=os.environ | {"PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def body(name: str) -> str:
    return BLOCKS[name][2]


def printed_after(name: str) -> str:
    """The ``<!-- printed -->`` block that follows block ``name`` on its page."""
    names = list(BLOCKS)
    following = BLOCKS[names[names.index(name) + 1]]
    assert following[0] == "printed", name
    return following[2] + "\n"


# ------------------------------------------------------------------------------ runners
FMPY_BUILD = "fmpy.md: cmmg build --out results/fmu --model bladder"
FMPY_SIMULATE = "fmpy.md: from fmpy import simulate_fmu"
FMPY_EXAMPLE = "fmpy.md: python examples/simulate_sham.py results/fmu/CMM"


def run_fmpy_page(cwd: Path) -> None:
    """docs/fmpy.md top to bottom: build, simulate (two days at 2 s), the example."""
    shell(body(FMPY_BUILD), cwd)
    assert python(body(FMPY_SIMULATE), cwd) == printed_after(FMPY_SIMULATE)
    assert shell(body(FMPY_EXAMPLE), cwd).splitlines()[-1].startswith("2 voids")
    assert (cwd / "results" / "sham_fmpy.png").stat().st_size > 10_000


def run_scenario_table(name: str, cwd: Path) -> None:
    """A scenario table of docs/cosimulation.md, appended to boo_gf1 in scenarios/: it loads."""
    from cmmg_fmu import scenario

    scenarios = cwd / "own"
    shutil.copytree(ROOT / "scenarios", scenarios)
    path = scenarios / "mine.toml"
    path.write_text((ROOT / "scenarios" / "boo_gf1.toml").read_text() + "\n" + body(name) + "\n")
    sc = scenario.load(path)
    table = tomllib.loads(body(name))
    assert (sc.urethra or sc.inflow) is not None and set(table) <= {"urethra", "inflow"}


def run_calibrate(name: str, cwd: Path) -> None:
    """``cmmg calibrate mydata.toml``, with the paper's sham data as mydata.toml."""
    shutil.copy(ROOT / "scenarios" / "data" / "sham_rat.toml", cwd / "mydata.toml")
    printed = shell(body(name), cwd)
    assert printed.splitlines()[-1].startswith("parameter set written to my_bladder.toml")


def run_ssp_page(name: str, cwd: Path) -> None:
    """docs/ssp.md's exports (its second needs PURRUrethra.fmu here: built first)."""
    shell("cmmg build --out . --model purr_urethra", cwd)
    shell(body(name), cwd)
    for package in ("system.ssp", "boo.ssp"):
        assert (cwd / package).stat().st_size > 10_000


def run_fmi_ssp(name: str, cwd: Path) -> None:
    """docs/fmi.md's simulate_ssp of system.ssp (written first by ssp.md's command)."""
    shell("cmmg export-ssp --out system.ssp", cwd)
    python(body(name) + "\nassert abs(result['time'][-1] - 60.0) < 0.011\n", cwd)


def run_c_host(name: str, cwd: Path) -> None:
    """docs/c_host.md's build, compile and two sham days (288 steps of 600 s)."""
    printed = shell(body(name), cwd)
    assert "cycle_count" in printed and "last_void.volume" in printed


RUN = {
    FMPY_BUILD: None,  # run_fmpy_page runs the page's blocks in order
    FMPY_SIMULATE: None,
    FMPY_EXAMPLE: run_fmpy_page,
    "cosimulation.md: [urethra]": run_scenario_table,
    "cosimulation.md: [inflow]": run_scenario_table,
    "calibration.md: cmmg calibrate mydata.toml --out my_bladder.toml": run_calibrate,
    "ssp.md: cmmg export-ssp --out system.ssp": run_ssp_page,
    "fmi.md: from fmpy.ssp.simulation import simulate_ssp": run_fmi_ssp,
    "c_host.md: python -m fmu_build --out build": run_c_host,
}  # fmt: skip


def category(name: str) -> str:
    label, _, _ = BLOCKS[name]
    if name in RUN:
        return "run"
    if label.startswith("output: ") or label == "printed":
        return "output"
    if name.startswith("cli.md: "):
        return "generated"
    if label.startswith("excerpt: ") and name in EXCERPTS:
        return "excerpt"
    return "unaccounted"


def test_every_block_is_run_or_labelled():
    assert len(BLOCKS) >= 40
    unaccounted = [n for n in BLOCKS if category(n) == "unaccounted"]
    assert unaccounted == [], "run it in RUN, or label it <!-- excerpt: why --> and list it"
    assert set(RUN) <= set(BLOCKS), set(RUN) - set(BLOCKS)
    assert EXCERPTS <= set(BLOCKS), EXCERPTS - set(BLOCKS)
    for name in EXCERPTS:  # an excerpt says why it is one
        assert len(BLOCKS[name][0].removeprefix("excerpt: ").split()) >= 4, name


@pytest.mark.parametrize("name", [n for n, f in RUN.items() if f is not None])
def test_block_runs_as_written(name, checkout_like):
    runner = RUN[name]
    if runner is run_fmpy_page:
        runner(checkout_like)
    else:
        runner(name, checkout_like)


def test_the_quick_start_lists_the_figures_cmmg_run_and_cmmg_figures_draw():
    from cmmg_fmu.results import figures

    text = (ROOT / "docs" / "quickstart.md").read_text()
    lists = re.findall(r"<!-- figures: (\w+) -->\n(.*?)<!-- /figures -->", text, re.S)
    listed = {which: re.findall(r"`(\w+\.png)`", block) for which, block in lists}
    assert listed["key"] == list(figures.KEY_FIGURES)
    every = [*figures.FIGURES, *figures.CLINICAL_FIGURES]
    assert sorted(listed["key"] + listed["rest"]) == sorted(every)


def test_a_default_simulate_fmu_run_misses_the_voids_as_fmpy_md_says(bladder_fmu):
    """fmpy.md asks for output_interval because fmpy's default samples the DefaultExperiment
    at most 1,000 times: one point every 256 s, a void lasts 12 s, and fmpy steps a
    co-simulation FMU from one output point to the next."""
    from fmpy import simulate_fmu

    text = (ROOT / "docs" / "fmpy.md").read_text()
    (every,) = re.findall(r"at no more than 1,000 points, one every (\d+) s", text)
    result = simulate_fmu(str(bladder_fmu), output=["Q", "cycle_count"])
    assert result["time"][1] - result["time"][0] == float(every)
    assert result["cycle_count"][-1] == 2  # the two days' voids happened
    assert result["Q"].max() == 0.0  # and fell between the output points
