"""Issue 14: the reference G&R coupling (drivers probed from the current state), the time unit
as a required key, the shipped variants and the paper-consistency checks, through the FMU."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from cmmg_fmu import scenario
from cmmg_fmu.cosim import inprocess
from cmmg_fmu.gr import coupling, master
from cmmg_fmu.scenario import ScenarioError
from cmmg_fmu.studies import gr_convergence as gc
from cmmg_fmu.studies import sweep

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("void_volume_ml", "void_duration_s", "P_max_Pa", "R_F_mm", "m_smc", "lambda_Rm")


def law_of(name: str) -> dict:
    """The growth law and obstruction of scenarios/boo_NAME.toml, as short_gf1 changes."""
    sc = scenario.load(ROOT / "scenarios" / f"boo_{name}.toml")
    return {"growth_law": sc.growth_law, "obstruction": sc.obstruction}


def short_gf1(**changes) -> scenario.Scenario:
    """boo_gf1 with 2 sham days and 7.5 days after the obstruction: the failed contraction,
    the leaky phase and the first ~25 small voids after voiding returns (day ~6)."""
    sc = scenario.load(ROOT / "scenarios" / "boo_gf1.toml")
    return replace(sc, **({"sham_days": 2.0, "days": 7.5, "trace_days": []} | changes))


@pytest.mark.parametrize("host", ["fmu", "in-process"])
@pytest.mark.parametrize("law", ["gf1", "gf2", "gf3"])
def test_reference_with_one_evaluation_is_the_per_void_scheme(bladder_fmu, host, law):
    """n = 1 probes, at the start of each interval, exactly the void that then happens: its
    rows are the per-void scheme's (decision 31), for each law's driver (void volume, mean
    flow, contractile range). The probes also restore the FMU state exactly, or the real
    voids would differ. Tolerance: the voids' G&R updates come one relaxation apart in the
    two schemes (seconds in hours: < 1e-3 relative measured 3e-4)."""
    sc = short_gf1(**law_of(law))
    fmu = bladder_fmu if host == "fmu" else None
    per_void = master.run(replace(sc, coupling="per-void"), fmu, host=host).rows
    ref = master.run(replace(sc, coupling_evaluations=1), fmu, host=host).rows
    v1 = [r for r in per_void if r["phase"] == "void" and r["tau_days"] > 0.0]
    v2 = [r for r in ref if r["phase"] == "void" and r["tau_days"] > 0.0]
    assert len(v1) == len(v2) > 10
    for a, b in zip(v1, v2, strict=True):
        for key in KEYS:
            assert b[key] == pytest.approx(a[key], rel=1e-3), key


def _run_counting_probes(sc, monkeypatch, keep: bool) -> tuple[str, int, int]:
    """The run's rows and traces as JSON (NaN-safe equality), the FMU states saved (one a
    probe) and restored (a probe not kept as the real void)."""
    counts = {"save": 0, "restore": 0}

    class Counting(inprocess.InProcessHost):
        def save(self):
            counts["save"] += 1
            return super().save()

        def restore(self, saved):
            counts["restore"] += 1
            return super().restore(saved)

    go = coupling.ReferenceRun.go

    def counted_go(self):
        result = go(self)
        counts["kept"] = self.kept
        return result

    monkeypatch.setattr(inprocess, "InProcessHost", Counting)
    monkeypatch.setattr(coupling.ReferenceRun, "keep_probes", keep)
    monkeypatch.setattr(coupling.ReferenceRun, "go", counted_go)
    r = master.run(sc, None, host="in-process")
    rows = json.dumps([r.rows, sorted(r.traces.items())])
    assert counts["kept"] == counts["save"] - counts["restore"]  # what work_counts reports
    return rows, counts["save"], counts["restore"]


def _obstructed_voids(rows_json: str) -> list[dict]:
    return [r for r in json.loads(rows_json)[0] if r["phase"] == "void" and r["tau_days"] > 0]


def test_kept_probes_change_no_row(monkeypatch):
    """Decision 44: a probe's void kept as the real one is the void the master would have
    stepped to, bit for bit, and keeping saves an episode for most voids (n = 5: the last
    probe of each)."""
    sc = short_gf1()
    kept, probes, restored = _run_counting_probes(sc, monkeypatch, keep=True)
    plain, probes_plain, restored_plain = _run_counting_probes(sc, monkeypatch, keep=False)
    assert kept == plain
    assert probes == probes_plain == restored_plain
    assert probes - restored >= 0.8 * len(_obstructed_voids(kept))


@pytest.mark.parametrize("key", ["trace_days", "release_day"])
def test_no_probe_is_kept_across_a_trace_or_an_input_change(key, monkeypatch):
    """A trace (whose samples begin inside the void that passes the trace day) and an input
    change (the release) that fall in the middle of a void: neither may be skipped by
    keeping a probe run without them."""
    rows, _, _ = _run_counting_probes(short_gf1(), monkeypatch, keep=True)
    void = _obstructed_voids(rows)[2]
    day = void["tau_days"] - 0.5 * void["void_duration_s"] / master.DAY
    sc = short_gf1(**{key: [day] if key == "trace_days" else day})
    kept, _, _ = _run_counting_probes(sc, monkeypatch, keep=True)
    plain, _, _ = _run_counting_probes(sc, monkeypatch, keep=False)
    assert kept == plain


def _run_at_start(sc: scenario.Scenario) -> coupling.ReferenceRun:
    """A reference run of ``sc`` on a started in-process host (t = 0), before its first step."""
    from cmmg_fmu.parameters import get

    values = get(sc.parameters).values() | sc.overrides
    host = inprocess.InProcessHost()
    host.start(values)
    run = coupling.ReferenceRun(sc, values, host, None)
    run.sub_step = 3600.0
    return run


def test_keeps_a_probe_only_where_nothing_comes_between():
    """``_keeps`` (decision 44) at its edges: a void that ends 1e-6 s or less before the next
    input change (here the obstruction at tau = 0) or the run's end is not kept, nor one
    whose trigger is within 1e-6 s of the sub-step's end, nor any with an external urethra
    or inflow."""
    sc = short_gf1()
    run = _run_at_start(sc)
    t_change = run.t_obstruct  # the first change, the obstruction
    assert run._keeps(0.0, 3000.0, 3100.0)
    edge = min(0.0 + run._time_to_next_change(), run.t_end) - 1e-6
    assert not run._keeps(0.0, 3000.0, edge)
    assert not run._keeps(0.0, 3000.0, t_change - 0.5e-6)
    assert not run._keeps(0.0, 3600.0 - 0.5e-6, 3700.0)  # the trigger at the sub-step's end
    assert not run._keeps(0.0, 3000.0, t_change + 1.0)  # the change inside the void
    run.host.close()
    for other in (
        scenario.load(ROOT / "scenarios" / "boo_purr.toml"),
        scenario.load(ROOT / "scenarios" / "sham_csv_inflow.toml"),
    ):
        run = _run_at_start(replace(other, trace_days=[], coupling="reference"))
        assert not run._keeps(0.0, 3000.0, 3100.0), other.name
        run.host.close()


def test_one_evaluation_runs_one_episode_a_void(monkeypatch):
    """With n = 1 every probe spans its interval's whole sub-step, so all are kept but two:
    the failed contraction's (tau = 0) and the void cut by the run's end. The first void
    after the leaky phase is run without a probe (the leaky phase ends by filling). So the
    reference scheme with n = 1 costs what the per-void scheme costs, one episode a void."""
    sc = short_gf1(coupling_evaluations=1)
    rows, probes, restored = _run_counting_probes(sc, monkeypatch, keep=True)
    voids = sum(r["phase"] == "void" and r["tau_days"] > 0 for r in json.loads(rows)[0])
    assert probes - restored == voids - 1 and restored == 2


def test_more_evaluations_move_the_voids_less_and_less(bladder_fmu):
    """The reference scheme converges: over the first voids after voiding returns, n = 5
    is closer to n = 20 than n = 1 is (first order in the interval: about 4x closer)."""
    runs = {n: master.run(short_gf1(coupling_evaluations=n), bladder_fmu).rows for n in (1, 5, 20)}

    def at(rows, key):
        return gc.at_day(rows, 7.0, key)

    for key in ("void_volume_ml", "m_smc"):
        ref = at(runs[20], key)
        err1, err5 = (abs(at(runs[n], key) / ref - 1.0) for n in (1, 5))
        assert err5 < 0.5 * err1, (key, err1, err5)


def test_time_unit_is_required(tmp_path):
    text = (ROOT / "scenarios" / "boo_gf1.toml").read_text()
    line = next(x for x in text.splitlines() if x.startswith("time_unit_days"))
    path = tmp_path / "no_unit.toml"
    path.write_text(text.replace(line, ""))
    with pytest.raises(ScenarioError, match="missing key 'growth.time_unit_days'"):
        scenario.load(path)


def test_coupling_keys_are_checked(tmp_path):
    text = (ROOT / "scenarios" / "boo_gf1.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(text.replace('law = "GF1"', 'law = "GF1"\ncoupling = "implicit"'))
    with pytest.raises(ScenarioError, match="growth.coupling = 'implicit' is not allowed"):
        scenario.load(path)
    path.write_text(text.replace('law = "GF1"', 'law = "GF1"\ncoupling_evaluations = 0'))
    with pytest.raises(ScenarioError, match="growth.coupling_evaluations = 0"):
        scenario.load(path)


def test_shipped_scenarios_agree_on_the_time_unit_and_coupling():
    """Every shipped scenario states its time unit: the fitted 33.41 d, 30 d in the
    per-month variants, the assumed 100 d of human_boo (decision 43); the
    production coupling unless it says why not (decision 18)."""
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        sc = scenario.load(path)
        expected = 30.0 if path.stem.endswith("_per_month") else 33.41
        if path.stem == "human_boo":
            expected = 100.0
        assert sc.time_unit_days == expected, path.name
        if sc.coupling != "reference":
            assert 'coupling = "per-void"' in path.read_text(), path.name


@pytest.mark.parametrize("law", ["gf1", "gf2", "gf3"])
def test_variants_change_one_thing(law):
    base = scenario.load(ROOT / "scenarios" / f"boo_{law}.toml")
    t6 = scenario.load(ROOT / "scenarios" / f"boo_{law}_table6_alpha.toml")
    month = scenario.load(ROOT / "scenarios" / f"boo_{law}_per_month.toml")
    assert t6.obstruction == {"P_c": 8487.0, "alpha": 2.2075e10}  # Table 6, Pa and Pa.s/m3
    assert month.time_unit_days == 30.0 and month.obstruction == base.obstruction
    for variant in (t6, month):
        assert variant.growth_law == base.growth_law and variant.days == 35.0
        assert (variant.alpha_c, variant.alpha_m, variant.beta_m) == (3.6, 40.0, 5.0)


def test_layer_fraction_sweep_is_a_27_point_grid():
    sw = sweep.load(ROOT / "scenarios" / "sweeps" / "layer_fractions.toml")
    samples = sweep.sample_matrix(sw)
    assert len(samples) == 27
    assert {"parameters.r_LP": 0.2, "parameters.r_DL": 0.7, "parameters.r_AD": 0.1} in samples


def test_appendix_b_rule_for_k_c_from_table_a7():
    """Decision 33: Appendix B's rule on Table A.7's sham samples gives k_c^DL = 0.745 MPa
    (Table 6: 0.79) and k_c^LP = 11.70 MPa (Table 6: 11.7)."""
    k_lp = [9.79, 13.90, 13.19, 7.39]  # MPa, Table A.7 sham S1-S4
    k_dl = [0.70, 0.70, 1.16, 0.42]
    mean_dl = sum(k_dl) / 4
    ratio = sum(a / b for a, b in zip(k_lp, k_dl, strict=True)) / 4
    assert mean_dl == pytest.approx(0.745, abs=1e-9)
    assert mean_dl * ratio == pytest.approx(11.7, abs=0.005)
    assert 0.79 * ratio == pytest.approx(12.40, abs=0.005)  # what Table 6's k_c^DL would give


def test_interpolated_four_week_state_and_restoration_day():
    """Linear in time between the bracketing voids (synthetic rows, exact arithmetic)."""
    rows = [
        {"phase": "void", "tau_days": -0.5, "void_volume_ml": 0.8},
        {"phase": "leaky", "tau_days": 1.0, "void_volume_ml": 0.0},
        {"phase": "void", "tau_days": 10.0, "void_volume_ml": 0.2},
        {"phase": "void", "tau_days": 14.0, "void_volume_ml": 0.96},
        {"phase": "void", "tau_days": 30.0, "void_volume_ml": 0.8},
    ]
    assert gc.at_day(rows, 28.0, "void_volume_ml") == pytest.approx(0.96 - 0.16 * 14 / 16)
    # 95 % of 0.8 = 0.76 is crossed at 10 + 4 (0.56 / 0.76)
    assert gc.restoration_day(rows) == pytest.approx(10.0 + 4.0 * 0.56 / 0.76)
    assert math.isnan(gc.at_day(rows, 31.0, "void_volume_ml"))


def test_probes_through_a_coupled_host_restore_its_state(outlet_fmus, monkeypatch):
    """With a urethra FMU the host is a CoupledHost, which has no fmi2GetFMUstate of its own:
    the probes save and restore the coupled state serialized, and none is kept (decision
    44). With n = 1 no G&R update comes between a probe and the void that follows, so each
    probe's void must be that void exactly (boo_purr's PURR, to day 6.5 after the
    obstruction: the leaky phase and the first voids after it)."""
    sc = scenario.load(ROOT / "scenarios" / "boo_purr.toml")
    sc = replace(sc, sham_days=2.0, days=6.5, trace_days=[], coupling="reference")
    probed, pairs = [], []
    probe, real_void = coupling.ReferenceRun._probe, coupling.ReferenceRun._real_void

    def recorded_probe(self):
        drivers, t_end, kept = probe(self)
        probed.append((drivers, kept))
        return drivers, t_end, kept

    def checked_real_void(self):
        void = self._last_void()
        pairs.append((probed[-1], (void["volume"], void["Q_mean"], void["lambda_F"])))
        return real_void(self)

    monkeypatch.setattr(coupling.ReferenceRun, "_probe", recorded_probe)
    monkeypatch.setattr(coupling.ReferenceRun, "_real_void", checked_real_void)
    master.run(replace(sc, coupling_evaluations=1), outlet_fmus / "CMMGBladder.fmu")
    assert len(pairs) >= 3 and not any(kept for _, kept in probed)
    for (drivers, _), real in pairs:
        assert (drivers.void_volume, drivers.Q_mean, drivers.lambda_F) == real
