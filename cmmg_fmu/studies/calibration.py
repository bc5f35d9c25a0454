"""Calibration steps of Appendix B that need the void dynamics (root-finding with scipy)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, least_squares

from ..parameters import (
    bladder_from_values,
    get,
    inputs_from_values,
    settings_from_values,
    toml_writer,
)
from ..parameters.checks import ParameterError, check_parameters
from ..parameters.lab_data import LabData
from ..physics.appendix_b import (
    active_modulus,
    filled_radius,
    recruitment_from_deposition,
    smc_recruitment_stretch,
)
from ..physics.membrane import LAYER_NAMES, radius_from_volume
from ..physics.micturition import Micturition, VoidMetrics


def sham_void(values: Mapping[str, float], n_voids: int = 2, max_days: float = 30.0) -> VoidMetrics:
    """Metrics of the ``n_voids``-th void of a bladder started at V_start (in-process physics).

    Raises CalibrationError if the bladder has not voided ``n_voids`` times in ``max_days``
    (it leaks before its trigger: a passive pressure above P_c on the way to capacity)."""
    cycle = Micturition(
        bladder_from_values(values),
        inputs_from_values(values),
        settings_from_values(values),
        V_start=values["V_start"],
    )
    step = 3600.0
    while cycle.state.cycle_count < n_voids:
        if cycle.state.t > max_days * 86400.0:
            raise CalibrationError(
                f"no void {n_voids} within {max_days:g} days (P_c = {values['P_c']:.6g} Pa): "
                "the bladder leaks before it reaches its trigger volume"
            )
        cycle.advance(cycle.state.t + step)
    return VoidMetrics(**cycle.state.last)


def calibrate_alpha(
    values: Mapping[str, float], duration: float, bracket: tuple[float, float] = (1e9, 1e12)
) -> float:
    """alpha in Pa.s/m3 whose void lasts ``duration`` s (Appendix B: 'matching the experimental
    voiding duration'), by brentq through the real void dynamics."""

    def miss(alpha: float) -> float:
        return sham_void({**values, "alpha": alpha}).duration - duration

    return brentq(miss, *bracket, xtol=1.0, rtol=1e-10)


# --------------------------------------------------------------------------- Appendix B


@dataclass
class Step:
    """One derived parameter: value (SI), unit, the paper's Table 6 value, the assumption."""

    name: str
    value: float
    unit: str
    table6: float | None
    assumption: str

    @property
    def relative_difference(self) -> float | None:
        if self.table6 is None:
            return None
        return self.value / self.table6 - 1.0


TABLE6 = {
    "R_0": 3.0e-3, "R_F": 5.9e-3, "R_V": 1.7e-3, "lambda_F": 1.94, "k_nc": 1170.0,
    "k_act": 5770.0, "P_c": 1450.0, "alpha": 19800e6,
}  # fmt: skip


def from_lab_data(data: LabData, base: str = "sham") -> tuple[dict, list[Step]]:
    """Parameter values for a group's data by Appendix B, and the steps taken; data whose
    closed forms or fit give values the FMU would refuse raise CalibrationError (the FMU's own
    check, ``parameters.checks``), as do arithmetic failures, naming the file."""
    try:
        v, steps = _from_lab_data(data, base)
        check_parameters(v)
    except (ArithmeticError, ParameterError, ValueError, RuntimeError) as err:
        if isinstance(err, CalibrationError):
            raise
        raise CalibrationError(
            f"{data.source}: no parameter set from these data: {type(err).__name__}: {err}; "
            "nothing written"
        ) from None
    return v, steps


def _from_lab_data(data: LabData, base: str = "sham") -> tuple[dict, list[Step]]:
    """Parameter values for a group's data by Appendix B, and the steps taken.

    Closed-form steps first (radii, stretches, k_nc, recruitment, lambda_Rm, k_act, P_c);
    then k_act, P_c and alpha are refined together with scipy's least_squares through the
    real void dynamics so that the simulated void has the measured peak pressure, residual
    volume and duration (the closed forms ignore that the stimulus is still rising when flow
    starts and decays before flow stops).
    """
    v = dict(get(base).values())
    steps: list[Step] = []

    def step(name, value, unit, assumption):
        steps.append(Step(name, value, unit, TABLE6.get(name), assumption))
        return value

    R_0 = step(
        "R_0",
        radius_from_volume(data.unloaded_volume),
        "m",
        "sphere of the explant's prolate-spheroid volume (Section 2.2.1, Appendix B)"
        if data.bladder_mass is None
        else "R_F / lambda_F with lambda_F assumed ([ultrasound] of the data file)",
    )
    R_F = step(
        "R_F",
        filled_radius(data.void_volume, data.residual_volume),
        "m",
        "sphere of V_F = V_void + V_res (Table 1)",
    )
    R_V = step("R_V", radius_from_volume(data.residual_volume), "m", "sphere of V_res")
    lam_F = step("lambda_F", R_F / R_0, "1", "R_F / R_0")
    lam_V = step("lambda_V", R_V / R_0, "1", "R_V / R_0")
    H_0, c = data.wall_thickness, v["k_nc_factor"]
    k_nc = step(
        "k_nc",
        data.max_filling_pressure * R_0 * lam_F / (2 * H_0 * c * (1 - lam_F**-6)),
        "Pa",
        f"collagen slack at kappa_F: P_fill = 2 H0 / (R0 lam^3) * c k_nc lam^2 (1 - lam^-6), "
        f"c = {c:g} (decision 2)",
    )
    if data.bladder_mass is not None:
        step("H_0", H_0, "m", "ultrasound bladder weight / (density 4 pi R_0^2)")
    v.update(R_0=R_0, H_0=H_0, k_nc=k_nc, V_start=data.residual_volume)
    if "urine_per_day" in data.measured:  # a clinical data set says how much is made a day
        v["Q_in"] = step(
            "Q_in", data.measured["urine_per_day"][0] / 86400.0, "m3/s", "urine per 24 h"
        )
    for layer in LAYER_NAMES:
        rc = recruitment_from_deposition(lam_F, data.deposition[layer])
        for q, x in zip(("min", "mode", "max"), rc, strict=True):
            v[f"lambda_Rc_{layer}_{q}"] = step(
                f"lambda_Rc_{layer}_{q}", x, "1", "Eq. 18 with the deposition stretches"
            )
        v[f"k_c_{layer}"] = data.k_c[layer]
    lam_m_h = v["lambda_m_h"]
    v["lambda_Rm"] = step(
        "lambda_Rm",
        smc_recruitment_stretch(lam_F, lam_m_h),
        "1",
        f"lambda_F / lambda_m,h with lambda_m,h = {lam_m_h:g} (Appendix B)",
    )
    P_act = data.max_void_pressure - data.max_filling_pressure
    k_act0 = active_modulus(
        P_act, H_0, R_0, v["lambda_Rm"], lam_m_h, v["lambda_m_min"], v["lambda_m_max"]
    )
    step("k_act (Eq. 25)", k_act0, "Pa", "p_act(lambda_m,h) = P_void^max - P_fill^max, S = 1")
    bladder = bladder_from_values({**v, "k_act": k_act0})
    P_c0 = bladder.pressure(lam_V, 1.0)
    step("P_c (Appendix B)", P_c0, "Pa", "no flow at the voided stretch: p(lambda_V, S=1) = P_c")
    k_act, P_c, alpha = _refine(v, data, k_act0, P_c0)
    step("k_act", k_act, "Pa", "refined: simulated peak void pressure = P_void^max")
    step("P_c", P_c, "Pa", "refined: simulated residual = V_res")
    if data.Q_max is None:
        step("alpha", alpha, "Pa.s/m3", "refined: simulated void duration = t_void")
    else:
        step("alpha", alpha, "Pa.s/m3", "refined: simulated peak flow = Q_max")
    v.update(k_act=k_act, P_c=P_c, alpha=alpha)
    return v, steps


def _refine(v: dict, data: LabData, k_act: float, P_c: float) -> tuple[float, float, float]:
    """k_act, P_c, alpha through the void dynamics (least squares in log space)."""
    by_flow = data.Q_max is not None  # a clinical data set: Q_max is what is measured best
    flow_target = data.Q_max if by_flow else data.void_duration
    targets = (data.max_void_pressure, data.residual_volume, flow_target)

    def misses(x):
        k, p, a = np.exp(x)
        try:
            void = sham_void({**v, "k_act": k, "P_c": p, "alpha": a})
        except CalibrationError:  # leaks before the trigger: far from every target
            return [1.0, 1.0, 1.0]
        got = (void.P_max, void.residual, void.Q_max if by_flow else void.duration)
        return [g / t - 1.0 for g, t in zip(got, targets, strict=True)]

    if by_flow:  # Eq. 13 at the peak: Q_max = (P_max - P_c) / alpha
        alpha0 = max(data.max_void_pressure - P_c, 0.1 * data.max_void_pressure) / data.Q_max
    else:
        alpha0 = 2e10 * data.void_duration / 12.0
    fit = least_squares(
        misses,
        np.log([k_act, P_c, alpha0]),
        x_scale=0.1,
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        diff_step=1e-6,
    )
    worst = max(abs(m) for m in fit.fun)
    if worst > 1e-4:
        raise CalibrationError(
            f"{data.source}: the void dynamics cannot reproduce the data (worst relative miss "
            f"{worst:.2g} after {fit.nfev} evaluations: {fit.message}); nothing written"
        )
    return tuple(float(x) for x in np.exp(fit.x))


class CalibrationError(RuntimeError):
    """A fit that did not converge; nothing is written."""


def write_parameter_file(
    values: dict, steps: list[Step], data: LabData, path: str | Path, base: str = "sham"
) -> None:
    """A parameter file (TOML) that scenarios can name with ``parameter_set = "FILE"``."""
    derived = {s.name: s for s in steps}
    lines = [
        f"# Written by `cmmg calibrate {toml_writer.comment(data.source)}` (Appendix B); SI units.",
        f"name = {toml_writer.string(data.name)}",
        f"base = {toml_writer.string(base)}",
        "",
        "[values]",
    ]
    for key, value in values.items():
        if isinstance(value, bool):
            continue
        note = derived[key].assumption if key in derived else "from the data or the base set"
        lines.append(f"{key} = {toml_writer.number(value)}  # {toml_writer.comment(note)}")
    # what a run of this set is compared with (cmmg_fmu.results.report.target_table)
    w = toml_writer
    lines += [
        "",
        "[data]",
        f"name = {w.string(data.name)}",
        f"file = {w.string(Path(data.source).name)}",
    ]
    if data.bladder_mass is not None:
        lines.append(f"bladder_mass = {w.number(data.bladder_mass)}  # kg, measured")
    for column, t in data.targets().items():
        band = "".join(f", {k} = {w.number(t[k])}" for k in ("low", "high") if t[k] is not None)
        label, mean = w.string(t["label"]), w.number(t["mean"])
        lines.append(f"targets.{column} = {{ label = {label}, mean = {mean}{band} }}")
    Path(path).write_text("\n".join(lines) + "\n")
