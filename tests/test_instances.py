"""Several FMU instances in one process do not interfere (each gives what it gives alone)."""

from __future__ import annotations

import pytest

from cmmg_fmu.parameters.sham import ALPHA_SHAM

ML = 1e-6


def void_metrics(driver):
    return [driver.get(f"last_void.{k}") for k in ("volume", "residual", "duration", "P_max")]


def test_two_instances_with_different_parameters_stepped_interleaved(make_driver):
    alone = {}
    for name, alpha in (("a", 2.2e10), ("b", 1.0e10)):
        d = make_driver(name).start(V_start=0.85 * ML, alpha=alpha)
        d.step(7200.0)
        alone[name] = void_metrics(d)
        d.close()
    a = make_driver("a").start(V_start=0.85 * ML, alpha=2.2e10)
    b = make_driver("b").start(V_start=0.85 * ML, alpha=1.0e10)
    for _ in range(720):  # 10 s steps, alternating between the instances
        a.step(10.0)
        b.step(10.0)
    together = {"a": void_metrics(a), "b": void_metrics(b)}
    a.close()
    b.close()
    assert together["a"] == pytest.approx(alone["a"], rel=1e-9)
    assert together["b"] == pytest.approx(alone["b"], rel=1e-9)
    assert together["a"][2] > 1.5 * together["b"][2]  # the stiffer urethra voids longer


def test_bladder_beside_urethra_fmus_in_one_process(make_driver, outlet_fmus, tmp_path):
    """Issue 6 item 2: a bladder and two urethra FMUs (all pythonfmu) loaded together give what
    each gives alone."""
    from conftest import Driver
    from fmpy import extract

    def urethra(name):
        fmu = outlet_fmus / f"{name}.fmu"
        return Driver(fmu, extract(str(fmu), unzipdir=str(tmp_path / name)), name).start()

    pressures = [1000.0, 1500.0, 3000.0, 8000.0]

    def flows(d):
        out = []
        for p in pressures:
            d.set(P=p)
            out.append(d.get("Q"))
            d.step(1.0)
        return out

    alone = {}
    for name in ("LinearUrethra", "PURRUrethra"):
        d = urethra(name)
        alone[name] = flows(d)
        d.close()
    b = make_driver("bladder").start(V_start=0.85 * ML)
    b.step(7200.0)
    bladder_alone = void_metrics(b)
    b.close()

    lin, purr = urethra("LinearUrethra"), urethra("PURRUrethra")
    b = make_driver("bladder").start(V_start=0.85 * ML)
    together = {"LinearUrethra": [], "PURRUrethra": []}
    for p in pressures:
        for name, d in (("LinearUrethra", lin), ("PURRUrethra", purr)):
            d.set(P=p)
            together[name].append(d.get("Q"))
            d.step(1.0)
        b.step(1800.0)
    assert void_metrics(b) == pytest.approx(bladder_alone, rel=1e-9)
    assert together == alone
    assert together["LinearUrethra"][2] == pytest.approx((3000.0 - 1450.0) / ALPHA_SHAM)
    for d in (lin, purr, b):
        d.close()
