"""Several FMU instances in one process do not interfere (each gives what it gives alone)."""

from __future__ import annotations

import pytest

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
