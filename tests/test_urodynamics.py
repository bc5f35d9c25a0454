"""Issue 16: clinical void metrics (hand calculations and a second method through the real
FMU), the human data file and its calibrated set, the human scenarios against their data,
the obstruction steps, and the urodynamic figures."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cmmg_fmu import scenario
from cmmg_fmu.cosim.host import FMUHost
from cmmg_fmu.gr import master
from cmmg_fmu.parameters import get, lab_data, read_toml
from cmmg_fmu.physics import urodynamics as u
from cmmg_fmu.physics.membrane import radius_from_volume
from cmmg_fmu.results import files, report
from cmmg_fmu.studies.calibration import from_lab_data

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "scenarios" / "data" / "human_adult_male.toml"
CM = u.CMH2O
ML = 1e-6


# --------------------------------------------------------------------- hand calculations
def test_indices_in_si_are_the_ics_numbers():
    """PdetQmax 40 cmH2O at Qmax 20.5 ml/s: BOOI = 40 - 41 = -1, BCI = 40 + 102.5 = 142.5."""
    P, Q = 40.0 * CM, 20.5 * ML
    assert u.booi(P, Q) / CM == pytest.approx(-1.0, abs=1e-12)
    assert u.bci(P, Q) / CM == pytest.approx(142.5, abs=1e-12)
    m = u.clinical_metrics(300 * ML, 100 * ML, Q, P)
    assert m["voiding_efficiency"] == pytest.approx(0.75, abs=1e-15)
    assert (m["BOOI_class"], m["BCI_class"]) == (0, 1)


@pytest.mark.parametrize(
    ("booi", "klass"), [(19.99, 0), (20.0, 1), (40.0, 1), (40.01, 2), (-30.0, 0), (200.0, 2)]
)
def test_booi_classes_at_the_ics_limits(booi, klass):
    assert u.booi_class(booi * CM) == klass


@pytest.mark.parametrize(("bci", "klass"), [(99.99, 0), (100.0, 1), (150.0, 1), (150.01, 2)])
def test_bci_classes_at_the_ics_limits(bci, klass):
    assert u.bci_class(bci * CM) == klass


def test_from_samples_of_a_triangular_flow():
    """A triangle 0 -> 20 ml/s at 5 s -> 0 at 20 s sampled every 10 ms: 200 ml (the
    trapezoidal rule is exact with the vertices on the grid), Qave 10 ml/s, TQmax 5 s and
    the flow time 20 s to one sample; PdetQmax the pressure at the peak sample."""
    h = 0.01
    t = [-1.0 + h * i for i in range(2201)]
    Q = [max(0.0, min(x / 5.0, (20.0 - x) / 15.0)) * 20 * ML for x in t]
    P = [1000.0 + 3000.0 * q / (20 * ML) for q in Q]
    m = u.from_samples(t, Q, P)
    assert m["volume"] == pytest.approx(200 * ML, rel=1e-9)
    assert m["Q_max"] == pytest.approx(20 * ML, rel=1e-9)
    assert m["P_det_Q_max"] == pytest.approx(4000.0, rel=1e-9)
    assert m["time_to_Q_max"] == pytest.approx(5.0, abs=h)
    assert m["duration"] == pytest.approx(20.0, abs=h)
    assert m["Q_mean"] == pytest.approx(10 * ML, rel=2 * h / 20.0)  # one sample of 20 s


def test_clinical_row_of_a_leaky_step_has_no_numbers():
    row = u.clinical_row({"residual": 1e-4})
    assert row["BOOI_cmH2O"] == 0.0 and row["BOOI_class"] == ""


# --------------------------------------------------------------------- through the FMU
def _fine_void(fmu: Path, values: dict, step: float = 0.02) -> tuple[dict, list]:
    """The FMU's second void: its last_void outputs and the (t, Q, P) samples at ``step``."""
    host = FMUHost(fmu)
    try:
        host.start({k: v for k, v in values.items() if k in host.vr})
        while host.get_int("cycle_count") < 1:
            host.step(3600.0)
        # to the next trigger, then finely through the episode
        while host.get_int("phase") == 0:
            t_next = host.get(["t_next_event"])["t_next_event"]
            host.step(max(t_next - host.t, 1e-6))
        samples = []
        while host.get_int("cycle_count") < 2:
            host.step(step)
            out = host.get(["Q", "P"])
            samples.append((host.t, out["Q"], out["P"]))
        names = [n for n in host.vr if n.startswith("last_void.")]
        metrics = {n.split(".", 1)[1]: x for n, x in host.get(names).items()}
        metrics |= {f"{k}_class": host.get_int(f"last_void_class.{k}") for k in ("BOOI", "BCI")}
        return metrics, samples
    finally:
        host.close()


def test_fmu_clinical_outputs_against_the_sampled_void(bladder_fmu):
    """The human void's clinical outputs: the indices follow their definitions to rounding,
    and the event-exact metrics agree with a 20 ms sampling of Q and P (a second method):
    Qmax, PdetQmax and volume to 0.5 %, time to Qmax to two samples."""
    m, samples = _fine_void(bladder_fmu, get("human_adult_male").values())
    assert m["BOOI"] == pytest.approx(m["P_det_Q_max"] - 2 * CM / ML * m["Q_max"], rel=1e-12)
    assert m["BCI"] == pytest.approx(m["P_det_Q_max"] + 5 * CM / ML * m["Q_max"], rel=1e-12)
    assert m["BOOI"] == u.booi(m["P_det_Q_max"], m["Q_max"])
    assert (m["BOOI_class"], m["BCI_class"]) == (u.booi_class(m["BOOI"]), u.bci_class(m["BCI"]))
    assert m["voiding_efficiency"] == pytest.approx(
        m["volume"] / (m["volume"] + m["residual"]), rel=1e-12
    )
    t, Q, P = zip(*samples, strict=True)
    s = u.from_samples(t, Q, P)
    assert s["Q_max"] == pytest.approx(m["Q_max"], rel=5e-3)
    assert s["P_det_Q_max"] == pytest.approx(m["P_det_Q_max"], rel=5e-3)
    assert s["volume"] == pytest.approx(m["volume"], rel=5e-3)
    assert s["time_to_Q_max"] == pytest.approx(m["time_to_Q_max"], abs=0.04)
    # the linear urethra (Eq. 13): flow peaks with the pressure
    assert m["P_det_Q_max"] == pytest.approx(m["P_max"], rel=1e-9)


def test_fmu_classes_are_integer_outputs(bladder_fmu):
    host = FMUHost(bladder_fmu)
    try:
        assert host.type["last_void_class.BOOI"] == "Integer"
        assert host.type["last_void_class.BCI"] == "Integer"
    finally:
        host.close()


# --------------------------------------------------------------------- data and calibration
def test_human_data_geometry_from_the_ultrasound_weight():
    """R_0 = R_F / lambda_F and H_0 = weight / (density 4 pi R_0^2) (the membrane's wall)."""
    d = lab_data.load(DATA)
    R_F = radius_from_volume(d.void_volume + d.residual_volume)
    R_0 = R_F / 1.94
    assert d.diameter / 2 == pytest.approx(R_0, rel=1e-12)
    assert d.wall_thickness == pytest.approx(35.44e-3 / (1e3 * 4 * math.pi * R_0**2), rel=1e-12)
    assert d.Q_max == pytest.approx(20.5e-6, rel=1e-12)
    assert d.targets()["Q_max_ml_s"] == {
        "label": "Qmax (ml/s)", "mean": pytest.approx(20.5), "low": pytest.approx(16.6),
        "high": pytest.approx(24.4),
    }  # fmt: skip


@pytest.mark.parametrize(
    ("name", "mass"), [("human_adult_male", 35.44), ("human_adult_female", 32.25)]
)
def test_shipped_human_set_is_what_calibrate_derives_from_the_data_file(name, mass):
    """The registered sets are `cmmg calibrate` of their data files, current."""
    values, _ = from_lab_data(lab_data.load(DATA.with_name(f"{name}.toml")))
    shipped = get(name)
    for key in ("R_0", "H_0", "k_nc", "k_act", "P_c", "alpha", "Q_in", "lambda_Rm", "V_start"):
        assert shipped.value(key) == pytest.approx(values[key], rel=1e-6), key
    assert shipped.meta["bladder_mass"] == pytest.approx(mass * 1e-3)
    assert "voids_per_day" in shipped.meta["targets"]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(explant={"diameter": 1, "height": 1, "wall_thickness": 1}),
         "exactly one of [explant] and [ultrasound]"),
        (lambda d: [d["cystometry"].pop(k) for k in ("Q_max", "void_duration")],
         "void_duration or Q_max"),
        (lambda d: d["cystometry"].update(Q_max={"mean": 20, "low": 25, "high": 30}),
         "low <= mean <= high"),
        (lambda d: d["cystometry"].update(Q_max={"mean": 20, "spread": 3}),
         "{mean, sd} or {mean, low, high}"),
        (lambda d: d["ultrasound"].update(lambda_F=0.9), "ultrasound.lambda_F = 0.9"),
    ],
)  # fmt: skip
def test_bad_human_data_is_refused_naming_the_key(edit, message):

    data = read_toml(DATA, lab_data.DataError, "data file")
    edit(data)
    with pytest.raises(lab_data.DataError, match=None) as err:
        lab_data.from_dict(data, "h.toml")
    assert message in str(err.value) and str(err.value).startswith("h.toml")


# --------------------------------------------------------------------- scenarios
@pytest.mark.parametrize(
    "steps",
    [[[10.0, 2000.0]], [[10.0, 2000.0, 1e8], [5.0, 2500.0, 2e8]], [[10.0, 2000.0, -1.0]], 3],
)
def test_bad_obstruction_steps_are_refused(steps):
    data = read_toml(ROOT / "scenarios" / "human_boo.toml", ValueError, "s")
    data["obstruction"]["steps"] = steps
    with pytest.raises(scenario.ScenarioError, match="obstruction.steps"):
        scenario.from_dict(data, "b.toml")


@pytest.fixture(scope="module")
def human_adult(outlet_fmus, tmp_path_factory):
    sc = scenario.load(ROOT / "scenarios" / "human_adult.toml")
    result = master.run(sc, outlet_fmus / "CMMGBladder.fmu")
    out = tmp_path_factory.mktemp("h") / "human_adult"
    files.write_results(result, out, every_figure=True)
    return result, out


def test_human_adult_reproduces_its_data_file(human_adult):
    """A week with the diurnal inflow: every value of the data file inside its stated band,
    compared over the days the table names; the wall thickness is compared over the range of
    fillings it was measured at (> 50 % of capacity, [D]), not at capacity alone."""
    result, out = human_adult
    table = report.target_table(result.rows, False, result.data)
    assert {r["when"] for r in table} == {"days 0 to 7 (31 voids)"}
    by = {r["quantity"]: r for r in table}
    for q, r in by.items():
        if q.startswith("wall thickness"):
            continue
        assert r["inside_band"], (q, r["this_run"], r["experiment_band"])
    assert 4.0 <= by["voids per 24 h"]["this_run"] <= 8.0
    # thickness H_0 / lambda^2 from capacity down to half of it overlaps [D]'s IQR 1.5-2.0
    thick = by["wall thickness at capacity (mm)"]["this_run"]
    at_half = thick * 2 ** (2 / 3)
    assert thick <= 2.0 and at_half >= 1.5
    summary = (out / "summary.json").read_text()
    assert '"timeline": null' in summary  # no obstruction, no 'after obstruction'
    rows = files.read_cycles(out / "cycles.csv")
    assert {r["BOOI_class"] for r in rows} == {"unobstructed"}
    assert {r["BCI_class"] for r in rows} == {"normal"}
    for name in ("uroflow.png", "pressure_flow_ics.png", "bladder_diary.png"):
        assert (out / name).stat().st_size > 10_000, name
    assert not (out / "model_vs_experiment.png").exists()  # the rat's Table 2 figure
    # each traced void (diurnal inflow: the trigger moves) is whole: its sampled volume is
    # the void's to 1 %
    assert sorted(result.traces) == [0.5, 3.0, 6.0]
    for day, trace in result.traces.items():
        void = next(r for r in result.rows if r["phase"] == "void" and r["tau_days"] >= day)
        s = u.from_samples(*zip(*((x["time"], x["Q"], x["P"]) for x in trace), strict=True))
        assert s["volume"] / ML == pytest.approx(void["void_volume_ml"], rel=0.01), day


def test_human_adult_diary_follows_the_diurnal_inflow(human_adult):
    """More voids by day than by night: the inflow peaks at 14:00 and is lowest at 02:00."""
    rows = [r for r in human_adult[0].rows if r["phase"] == "void"]
    day = sum(1 for r in rows if 8.0 <= r["clock_h"] < 20.0)
    night = len(rows) - day
    assert day > night


def test_human_boo_becomes_obstructed_and_the_wall_thickens(bladder_fmu):
    """The monthly steps of human_boo.toml to day 100: BOOI from unobstructed (before tau = 0)
    to obstructed (> 40 cmH2O) by the last step's effect, PdetQmax rising, Qmax falling,
    the wall thickening by SMC growth (GF1)."""
    data = read_toml(ROOT / "scenarios" / "human_boo.toml", ValueError, "s")
    data["protocol"]["days"] = 100.0  # the file runs 180 days; the 4th step acts by day 92
    data["output"] = {"trace_days": [], "figures": False}
    # what is tested is the clinical picture, not the G&R coupling (test_gr_reference): the
    # per-void scheme (decision 18) gives it at a fifth of the production scheme's cost
    data["growth"]["coupling"] = "per-void"
    sc = scenario.from_dict(data, str(ROOT / "scenarios" / "human_boo.toml"))
    rows = [r for r in master.run(sc, bladder_fmu).rows if r["phase"] == "void"]
    before = [r for r in rows if r["tau_days"] <= 0.0]
    last = rows[-1]
    assert {r["BOOI_class"] for r in before} == {"unobstructed"}
    assert last["BOOI_class"] == "obstructed" and last["BOOI_cmH2O"] > 40.0
    assert last["P_det_Q_max_cmH2O"] > before[-1]["P_det_Q_max_cmH2O"] + 10.0
    assert last["Q_max_ml_s"] < 0.5 * before[-1]["Q_max_ml_s"]
    assert last["thickness_mm"] > 1.2 * before[-1]["thickness_mm"]
    assert last["mass_g"] > before[-1]["mass_g"]
    # the urethra changed on the step days: the BOOI jumps after each step (days 30, 60, 90)
    booi = [(r["tau_days"], r["BOOI_cmH2O"]) for r in rows if r["tau_days"] > 0.0]
    for step_day in (30.0, 60.0, 90.0):
        pre = [b for d, b in booi if d < step_day][-1]
        post = [b for d, b in booi if d >= step_day][0]
        assert post > pre + 3.0, step_day
