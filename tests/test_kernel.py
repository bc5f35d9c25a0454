"""The segment kernel (cmmg_fmu/physics/kernel.py; docs/model.md, decisions 47-49): compiled
and pure-Python paths give the same numbers to the bit, its integrator is dopri.py's to the
bit, its Brent's method finds scipy's roots, and the FMU ships it under its own package name
and runs either path."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import scipy.optimize
from fresh_interpreter import engine_run
from hypothesis import given, settings
from hypothesis import strategies as st

from cmmg_fmu.cosim import fmu_cache
from cmmg_fmu.parameters import bladder_from_values, get, inputs_from_values, settings_from_values
from cmmg_fmu.physics import dopri, kernel_loader
from cmmg_fmu.physics.micturition import Micturition
from fmu_build.build import find_compiler
from fmu_build.kernel import compile_kernel

ROOT = Path(__file__).resolve().parents[1]
KERNEL = kernel_loader.KERNEL
SOURCE = kernel_loader.source_module("cmmg_fmu.physics._kernel_source_for_tests")
PATHS = [KERNEL, SOURCE]
needs_compiled = pytest.mark.skipif(
    not kernel_loader.COMPILED, reason="the compiled kernel is not built (setup.py build_ext)"
)


# ----------------------------------------------------------------------------- Brent


def _problem(kind: int, root: float, scale: float, shape: float):
    if kind == 0:
        return lambda x: (x - root) * (1.0 + shape * (x - root) ** 2)
    if kind == 1:
        return lambda x: math.tanh(scale * (x - root)) + shape * (x - root)
    if kind == 2:
        return lambda x: math.exp(shape * x) - math.exp(shape * root)
    return lambda x: (x - root) ** 3 * scale + shape * (x - root)


@settings(max_examples=3000, deadline=None)
@given(
    kind=st.integers(0, 3),
    root=st.floats(-100.0, 100.0),
    left=st.floats(1e-6, 50.0),
    right=st.floats(1e-6, 50.0),
    scale=st.floats(0.01, 100.0),
    shape=st.floats(0.01, 3.0),
    xtol=st.sampled_from([2e-12, 1e-14, 1e-9, 4 * 2.220446049250313e-16]),
)
def test_brentq_finds_scipys_root_to_the_bit(kind, root, left, right, scale, shape, xtol):
    """Decision 49: the same root as scipy.optimize.brentq, with its defaults, on random
    problems (four families, brackets around the root of every width)."""
    f = _problem(kind, root, scale, shape)
    a, b = root - left, root + right
    if f(a) * f(b) >= 0.0:  # rounding put the root outside the bracket
        return
    expected = scipy.optimize.brentq(f, a, b, xtol=xtol)
    for path in PATHS:
        assert path.brentq(f, a, b, xtol=xtol) == expected, path.__name__


def test_brentq_refuses_what_scipy_refuses():
    for path in PATHS:
        with pytest.raises(ValueError, match="different signs"):
            path.brentq(lambda x: x * x + 1.0, -1.0, 1.0)
        with pytest.raises(ValueError, match="xtol"):
            path.brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
        with pytest.raises(ValueError, match="rtol"):
            path.brentq(lambda x: x, -1.0, 1.0, rtol=1e-17)
        with pytest.raises(RuntimeError, match="did not converge"):
            path.brentq(lambda x: x - 0.3, -1.0, 1.0, maxiter=2)
        assert path.brentq(lambda x: x, 0.0, 1.0) == 0.0  # a root at an end


# ----------------------------------------------------------------------------- two paths


def _bladders() -> list:
    sham = get("sham").values()
    b = bladder_from_values(sham)
    remodelled = b.with_(m_smc=2.3, lambda_Rm=b.lambda_Rm * 1.2, m_c=1.7)
    return [b, remodelled]


@needs_compiled
def test_the_compiled_pressure_law_is_the_source_to_the_bit():
    for b in _bladders():
        compiled = b.pressure_function()
        source = SOURCE.PressureLaw(*compiled.arguments())
        for i in range(2001):
            lam = 0.3 + 2.7 * i / 2000
            for S in (0.0, 0.37, 1.0):
                assert compiled(lam, S) == source(lam, S) == b.pressure(lam, S), (lam, S)
            assert compiled.active_pressure(lam, 0.8) == b.active_pressure(lam, 0.8), lam
        for V in (0.0, 1e-9, 3.3e-8, 7.1e-7):
            assert compiled.stretch(V) == source.stretch(V) == b.stretch(V), V


def test_two_laws_keep_their_own_constants_on_both_paths():
    """Run as Python, a cclass's C arrays would be shared by its instances (Cython's pure
    mode declares them on the class): each law must keep its bladder's layers."""
    sham, remodelled = _bladders()
    for path in PATHS:
        laws = [path.PressureLaw(*b.pressure_function().arguments()) for b in (sham, remodelled)]
        for law, b in zip(laws, (sham, remodelled), strict=True):
            assert law(2.4, 0.5) == b.pressure(2.4, 0.5), path.__name__
    assert sham.pressure(2.4, 0.5) != remodelled.pressure(2.4, 0.5)


def _recorded_segments() -> list:
    """Every ODE segment of a sham cycle and of an obstructed one (with an hourly drain to a
    leak), as the kernel's Segment, its origin and tolerances."""
    recorded = []
    solve = KERNEL.solve

    def record(segment, *args):
        recorded.append((segment.arguments(), args))
        return solve(segment, *args)

    v = get("sham").values()
    cases = [(v, 87000.0), ({**v, "P_c": 8487.0, "alpha": 3.4e10}, 2 * 86400.0)]
    KERNEL.solve = record
    try:
        for values, t_end in cases:
            c = Micturition(
                bladder_from_values(values), inputs_from_values(values),
                settings_from_values(values), V_start=values["V_start"],
            )  # fmt: skip
            c.advance(t_end)
            for seg in (c._segment,):
                if seg is not None:
                    seg.settle()
    finally:
        KERNEL.solve = solve
    assert len({args[0][5] for args in recorded}) == 3  # all three flow laws
    return recorded


def _build(path, arguments):
    law, *rest = arguments
    return path.Segment(path.PressureLaw(*law), *rest)


def _points(sol, t0: float, t1: float, n: int = 40) -> list:
    return [sol(t0 + (t1 - t0) * i / n) for i in range(n + 1)]


@needs_compiled
def test_the_compiled_segment_is_the_source_to_the_bit():
    for arguments, (t0, t1, y0, y1, rtol, atol) in _recorded_segments():
        results = []
        for path in PATHS:
            sol = path.solve(_build(path, arguments), t0, t1, y0, y1, rtol, atol)
            end = sol.t_event if sol.status == 1 else t1
            results.append(
                (sol.status, sol.event, sol.y, sol.nfev, sol.attempts, sol.rejected,
                 _points(sol.sol, t0, end), repr(sol.t_event))
            )  # fmt: skip
        assert results[0] == results[1], arguments


def test_the_kernels_integrator_is_dopris_to_the_bit():
    """The segment's RK45 in C arrays against dopri.solve on the segment's right-hand side
    and event functions: the same steps, events and dense output."""
    for arguments, (t0, t1, y0, y1, rtol, atol) in _recorded_segments():
        seg = _build(KERNEL, arguments)
        ours = KERNEL.solve(seg, t0, t1, y0, y1, rtol, atol)
        ref = dopri.solve(seg.rhs, (t0, t1), [y0, y1], rtol, atol, seg.event_functions())
        assert (ours.status, ours.nfev) == (ref.status, ref.nfev)
        assert list(ours.y) == list(ref.y)
        end = t1
        if ours.status == 1:
            (hit,) = [i for i, ts in enumerate(ref.t_events) if ts]
            assert (ours.event, ours.t_event) == (hit, ref.t_events[hit][0])
            end = ours.t_event
        assert [list(y) for y in _points(ours.sol, t0, end)] == _points(ref.sol, t0, end)


# ----------------------------------------------------------------------------- selection


def _python(code: str, *args: str, pure: bool = False, cwd: Path = ROOT, path: Path = ROOT):
    """``python -c code args`` with ``path`` as PYTHONPATH, on the pure path if ``pure``."""
    env = {k: v for k, v in os.environ.items() if k != kernel_loader.PURE_ENV}
    env["PYTHONPATH"] = str(path)
    if pure:
        env[kernel_loader.PURE_ENV] = "1"
    return subprocess.run(
        [sys.executable, "-c", code, *args], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=900, check=True,
    )  # fmt: skip


PROBE = "from cmmg_fmu.physics import kernel_loader as k; print(k.COMPILED, k.KERNEL.__file__)"


@needs_compiled
def test_the_environment_variable_forces_the_pure_path_without_a_warning():
    forced = _python(PROBE, pure=True)
    assert forced.stdout.split()[0] == "False" and forced.stdout.strip().endswith("kernel.py")
    assert forced.stderr == ""
    default = _python(PROBE)
    assert default.stdout.split()[0] == "True" and default.stderr == ""


def test_without_a_built_kernel_the_source_runs_and_says_so_once(tmp_path):
    copy = tmp_path / "cmmg_fmu"
    shutil.copytree(ROOT / "cmmg_fmu", copy, ignore=shutil.ignore_patterns("*.so", "*.c"))
    code = PROBE + "; from cmmg_fmu.physics import micturition, dopri, membrane"
    out = _python(code, cwd=tmp_path, path=tmp_path)
    assert out.stdout.split()[0] == "False"
    assert out.stderr.count("RuntimeWarning") == 1
    assert "pure-Python kernel (it is not built)" in out.stderr


@needs_compiled
def test_a_build_older_than_the_source_is_not_run(tmp_path):
    """An edit of kernel.py without a rebuild runs the edit (the source), not the build."""
    copy = tmp_path / "cmmg_fmu"
    shutil.copytree(ROOT / "cmmg_fmu", copy)
    assert _python(PROBE, cwd=tmp_path, path=tmp_path).stdout.split()[0] == "True"
    source = copy / "physics" / "kernel.py"
    source.write_text(source.read_text() + "\n# an edit\n")
    out = _python(PROBE, cwd=tmp_path, path=tmp_path)
    assert out.stdout.split()[0] == "False"
    assert "not built from kernel.py as it is" in out.stderr


# ----------------------------------------------------------------------------- rows

ROWS = """
import json, sys
from dataclasses import replace
from pathlib import Path
from cmmg_fmu import scenario
from cmmg_fmu.gr import master
name, days = sys.argv[1], float(sys.argv[2])
sc = scenario.load(Path("scenarios") / f"{name}.toml")
sc = replace(sc, days=days, trace_days=[])
print(json.dumps([[[k, repr(v)] for k, v in sorted(r.items())]
                  for r in master.run(sc, None, host="in-process").rows]))
"""


def _rows(name: str, days: float, pure: bool) -> list:
    out = _python(ROWS, name, str(days), pure=pure)
    return json.loads(out.stdout.strip().splitlines()[-1])


@needs_compiled
@pytest.mark.parametrize(("name", "days"), [("sham", 3.0), ("boo_gf1", 6.0)])
def test_rows_are_the_same_to_the_bit_on_both_paths(name, days):
    """Sham voids and a boo_gf1 window (the sham days, the obstruction's first 6 days with
    the reference coupling's probes), in-process, row by row, every value's repr."""
    compiled = _rows(name, days, pure=False)
    pure = _rows(name, days, pure=True)
    assert len(compiled) >= 3
    for i, (a, b) in enumerate(zip(compiled, pure, strict=True)):
        assert a == b, i


# ----------------------------------------------------------------------------- FMU


@needs_compiled
def test_the_fmu_ships_the_compiled_kernel_under_its_own_package_name(bladder_fmu, tmp_path):
    with zipfile.ZipFile(bladder_fmu) as z:
        built = [n for n in z.namelist() if "/physics/kernel" in n and n.endswith(".so")]
    assert len(built) == 1
    result = engine_run("provenance", bladder_fmu, cwd=tmp_path)
    package = result["package"]
    kernel_file = result["files"][f"{package}.physics.kernel"]
    assert kernel_file.endswith(".so")
    assert Path(kernel_file).resolve().is_relative_to(Path(result["unzipped"]) / "resources")


@needs_compiled
def test_an_fmu_forced_onto_the_pure_path_runs_the_same_in_a_fresh_process(
    outlet_fmus, tmp_path, monkeypatch
):
    names = ["CMMGBladder", "LinearUrethra"]
    compiled = engine_run("simulate-all", outlet_fmus, *names, cwd=tmp_path)
    monkeypatch.setenv("CMMG_PURE_PYTHON", "1")
    provenance = engine_run("provenance", outlet_fmus / "CMMGBladder.fmu", cwd=tmp_path)
    package = provenance["package"]
    assert provenance["files"][f"{package}.physics.kernel"].endswith("kernel.py")
    pure = engine_run("simulate-all", outlet_fmus, *names, cwd=tmp_path)
    assert pure["runs"] == compiled["runs"]


# ----------------------------------------------------------------------------- build


def test_the_fmu_cache_key_covers_the_kernel_and_the_compiler(monkeypatch):
    names = {p.name for p in fmu_cache._sources()}
    assert {"kernel.py", "kernel_loader.py"} <= names  # physics/ and fmu_build/kernel.py
    before = fmu_cache.digest()
    monkeypatch.setenv("CC", "/bin/true")  # another "compiler", another --version line
    assert fmu_cache.digest() != before


def _package_copy(where: Path) -> Path:
    package = where / "cmmg_fmu_copy"
    shutil.copytree(ROOT / "cmmg_fmu", package, ignore=shutil.ignore_patterns("*.so", "*.c"))
    return package


def test_a_kernel_that_cannot_be_compiled_leaves_the_source(tmp_path, caplog):
    package = _package_copy(tmp_path)
    assert compile_kernel(package, "/bin/false", tmp_path / "cache") is None
    assert not list((package / "physics").glob("kernel*.so"))
    assert "ships the pure-Python kernel" in caplog.text


def test_the_kernel_is_compiled_once_for_every_fmu_build(tmp_path):
    cache = fmu_cache.cache_root() / "kernel"
    first = compile_kernel(_package_copy(tmp_path / "a"), find_compiler(), cache)
    (built,) = [p for p in cache.glob("*/kernel*.so") if p.read_bytes() == first.read_bytes()]
    stamp = built.stat().st_mtime_ns
    second = compile_kernel(_package_copy(tmp_path / "b"), find_compiler(), cache)
    assert second.read_bytes() == first.read_bytes() and built.stat().st_mtime_ns == stamp
