"""The master's rows, traces and checkpoints checked against what does not come from the
master (issue 17): the FMU's outputs read directly, the wall's geometry and Eqs. 26-27, the
stated checksum rule. In-process runs of a few days (a fraction of a second each), plus one
short run through the FMU with an inflow series."""

from __future__ import annotations

import base64
import hashlib
import itertools
import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from scenario_files import scenario_text

from cmmg_fmu import parameters, scenario
from cmmg_fmu.cosim.inprocess import InProcessHost
from cmmg_fmu.gr import master

ROOT = Path(__file__).resolve().parents[1]
DAY = 86400.0
ML = 1e-6  # m3
SHAM_MASS_G = 0.11  # Table 2
R_0_MM = parameters.get("sham").values()["R_0"] * 1e3
P_C_BOO = 8487.0  # Pa, the obstruction's opening pressure (scenario_files.OBSTRUCTION_BOO)


def sham(days: float) -> scenario.Scenario:
    sc = scenario.load(ROOT / "scenarios" / "sham.toml")
    return replace(sc, trace_days=[], sham_days=0.0, days=days)


def v_hat(m_smc: float) -> float:
    """Eq. 27 with the initial fractions of elastin, collagen and SMC (0.01, 0.29, 0.70)."""
    return 0.01 + 0.29 + 0.70 * m_smc


def sphere_ml(radius_mm: float) -> float:
    return 4.0 / 3.0 * math.pi * (radius_mm / 10.0) ** 3  # cm3 = ml


# The runs are function-scoped fixtures (a fraction of a second each): mutmut re-runs only
# the tests that ran a mutated function themselves, and a module-scoped fixture runs inside
# the first test that asks for it only.
@pytest.fixture
def sham_run():
    return master.run(sham(3.0), None, host="in-process")


@pytest.fixture
def first_void_read_directly():
    """The sham bladder run to the end of its first void without the master, stepping to the
    FMU's events, and its ``last_void.*`` outputs (SI) read then."""
    values = parameters.get("sham").values()
    host = InProcessHost()
    host.start(values)
    try:
        while host.get_int("cycle_count") == 0:
            t_next = host.get(["t_next_event"])["t_next_event"]
            host.step(min(max(t_next - host.t, 4.0 * math.ulp(host.t)), DAY))
        names = [f"last_void.{k}" for k in master.VOID_KEYS]
        void = {k.removeprefix("last_void."): v for k, v in host.get(names).items()}
        return void | {"t": host.t, "R_0": values["R_0"], "H_0": values["H_0"]}
    finally:
        host.close()


def test_a_void_row_is_the_fmus_last_void_in_the_columns_units(sham_run, first_void_read_directly):
    """Before any G&R acts (the first void), every void cell is the FMU's output in the
    column's unit: ml, ml/s, s, Pa, mm."""
    row, v = sham_run.rows[0], first_void_read_directly
    assert row["phase"] == "void"
    assert row["tau_days"] == pytest.approx(v["t"] / DAY, rel=1e-9)  # sham: tau = t
    assert row["tau_days"] == pytest.approx(v["t_end"] / DAY, rel=1e-9)  # the flow's end
    expect = {
        "void_volume_ml": v["volume"] / ML,
        "residual_volume_ml": v["residual"] / ML,
        "void_duration_s": v["duration"],
        "Q_max_ml_s": v["Q_max"] / ML,
        "Q_mean_ml_s": v["Q_mean"] / ML,
        "P_max_Pa": v["P_max"],
        "P_fill_max_Pa": v["P_fill_max"],
        "R_F_mm": v["R_0"] * v["lambda_F"] * 1e3,
        "R_V_mm": v["R_0"] * v["lambda_V"] * 1e3,
        "lambda_m_F": v["lambda_m_F"],
        "lambda_m_V": v["lambda_m_V"],
        "clock_h": (v["t_trigger"] / 3600.0) % 24.0,
    }
    for key, value in expect.items():
        assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    # and the values are the sham rat's of Table 2 (0.84 ml, 12 s), not just consistent
    assert row["void_volume_ml"] == pytest.approx(0.84, abs=0.03)
    assert row["void_duration_s"] == pytest.approx(12.0, abs=0.4)


def test_void_rows_are_consistent_with_the_spherical_wall(sham_run):
    """Geometry and Eqs. 26-27 on every void: the residual fills a sphere of R_V; the filled
    sphere of R_F holds the void and the residual (less the few ul that flowed in during
    the void); Q_mean is volume / duration; h = v_hat H_0 / lambda_F^2; mass = sham mass *
    v_hat."""
    sham_values = parameters.get("sham").values()
    H_0 = sham_values["H_0"] * 1e3  # mm
    R_0 = sham_values["R_0"] * 1e3
    voids = [r for r in sham_run.rows if r["phase"] == "void"]
    assert len(voids) == 3
    for r in voids:
        assert sphere_ml(r["R_V_mm"]) == pytest.approx(r["residual_volume_ml"], rel=1e-9)
        filled = r["void_volume_ml"] + r["residual_volume_ml"]
        assert sphere_ml(r["R_F_mm"]) == pytest.approx(filled, rel=1e-3)
        assert r["Q_mean_ml_s"] == pytest.approx(r["void_volume_ml"] / r["void_duration_s"])
        assert r["Q_mean_ml_s"] < r["Q_max_ml_s"] < 3.0 * r["Q_mean_ml_s"]
        g = v_hat(r["m_smc"])
        assert r["thickness_mm"] == pytest.approx(g * H_0 / (r["R_F_mm"] / R_0) ** 2, rel=1e-9)
        assert r["mass_g"] == pytest.approx(SHAM_MASS_G * g, rel=1e-12)
        assert 0.0 <= r["clock_h"] < 24.0
        # Eq. 18: fibre stretches (max, mode, min) = lambda_F / recruitment (min, mode, max);
        # the SMC stretch at kappa_F is lambda_F / lambda_Rm
        lam_F = r["R_F_mm"] / R_0
        assert r["lambda_m_F"] == pytest.approx(lam_F / r["lambda_Rm"], rel=1e-9)
        for layer in ("LP", "DL", "AD"):
            for fibre, recruitment in (("max", "min"), ("mode", "mode"), ("min", "max")):
                assert r[f"lambda_c_{layer}_{fibre}"] == pytest.approx(
                    lam_F / r[f"lambda_Rc_{layer}_{recruitment}"], rel=1e-12
                )
        # the sham bladder stays homeostatic: its state is the parameter set's
        for key in ("m_smc", "lambda_Rm", *(k for k in r if k.startswith("lambda_Rc_"))):
            assert r[key] == pytest.approx(sham_values[key], rel=1e-8), key


@pytest.fixture
def leaky_rows(tmp_path_factory):
    """boo_gf1 obstructed at once: the first contraction fails and the bladder leaks."""
    path = tmp_path_factory.mktemp("leaky") / "leaky.toml"
    path.write_text(scenario_text("leaky", sham_days=0.0, days=3.0))
    rows = master.run(scenario.load(path), None, host="in-process").rows
    return [r for r in rows if r["phase"] == "leaky"]


def test_a_leaky_row_has_zeros_for_the_void_and_the_state_it_leaks_at(leaky_rows):
    """docs/urodynamics.md: a leaky G&R row has zeros and empty classes; its volume is the
    sphere of R_F (no void: R_V = R_F), and once the leak has settled the pressure is the
    obstruction's opening pressure."""
    assert len(leaky_rows) > 10
    for r in leaky_rows:
        for key in ("void_volume_ml", "void_duration_s", "Q_max_ml_s", "Q_mean_ml_s"):
            assert r[key] == 0.0, key
        assert r["P_fill_max_Pa"] == 0.0
        assert (r["time_to_Q_max_s"], r["BOOI_class"], r["BCI_class"]) == (0.0, "", "")
        assert r["R_V_mm"] == r["R_F_mm"] and r["lambda_m_V"] == r["lambda_m_F"]
        assert sphere_ml(r["R_F_mm"]) == pytest.approx(r["residual_volume_ml"], rel=1e-9)
        assert r["clock_h"] == pytest.approx((r["tau_days"] * 24.0) % 24.0, abs=1e-9)  # tau = t
        lam = r["R_F_mm"] / R_0_MM
        assert r["lambda_c_DL_max"] == pytest.approx(lam / r["lambda_Rc_DL_min"], rel=1e-12)
    assert leaky_rows[-1]["P_max_Pa"] == pytest.approx(P_C_BOO, rel=1e-3)
    assert leaky_rows[-1]["residual_volume_ml"] > leaky_rows[0]["residual_volume_ml"]


# ---------------------------------------------------------------------- checkpoints
def _checkpoint(where: Path) -> Path:
    """The checkpoint a 3-day sham run leaves (written after 2 days) in ``out.partial``."""
    path = where / "out.partial" / "checkpoint.json"
    path.parent.mkdir()
    master.run(sham(3.0), None, host="in-process", checkpoint=path)
    return path


@pytest.fixture
def checkpoint_file(tmp_path) -> Path:
    return _checkpoint(tmp_path)


@pytest.fixture(scope="module")
def a_checkpoint(tmp_path_factory) -> Path:
    """One for the tests of the reader (they do not test the writer)."""
    return _checkpoint(tmp_path_factory.mktemp("ckpt"))


def test_the_checksum_is_sha256_of_the_canonical_json():
    """The rule stated for checkpoints: SHA-256 of every key but ``checksum``, as JSON with
    sorted keys and no whitespace, so that any tool (or a later version) can verify one."""
    data = {"t": 1.5, "checksum": "ignored", "a": [1, None, "x"], "b": {"z": 2, "y": True}}
    canonical = b'{"a":[1,null,"x"],"b":{"y":true,"z":2},"t":1.5}'
    assert master.checkpoint_checksum(data) == hashlib.sha256(canonical).hexdigest()
    assert (
        master.checkpoint_checksum({**data, "checksum": "other"})
        == hashlib.sha256(canonical).hexdigest()
    )


def test_a_written_checkpoint_verifies_by_the_stated_rule(checkpoint_file):
    data = json.loads(checkpoint_file.read_text())
    body = {k: v for k, v in data.items() if k != "checksum"}
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":")).encode("utf-8")
    assert data["checksum"] == hashlib.sha256(canonical).hexdigest()
    assert 2.0 * DAY <= data["t"] < 3.0 * DAY
    read = master.read_checkpoint(checkpoint_file)
    assert {k: v for k, v in read.items() if k not in ("rows", "traces")} == data
    # the rows, in the rows file the checkpoint names by its length and SHA-256
    text = master.rows_path(checkpoint_file).read_bytes()
    assert data["rows_file"] == {
        "count": len(read["rows"]), "bytes": len(text), "sha256": hashlib.sha256(text).hexdigest()
    }  # fmt: skip
    assert read["rows"] == [json.loads(line) for line in text.splitlines()]
    # the G&R reference it holds: the set points of the first void (sham_days = 0: tau = 0
    # from the start, and the set points are frozen from tau = 0 on)
    first = [r for r in read["rows"] if r["phase"] == "void"][0]
    assert data["reference"] == pytest.approx(
        [first["void_volume_ml"] * ML, first["Q_mean_ml_s"] * ML,
         first["lambda_m_F"] - first["lambda_m_V"]], rel=1e-13, abs=0.0
    )  # fmt: skip


def test_a_state_the_fmu_refuses_is_a_checkpoint_error(checkpoint_file):
    """A checkpoint with a good checksum whose FMU state the slave does not accept."""
    data = json.loads(checkpoint_file.read_text())
    data["fmu_state"] = base64.b64encode(b'{"not": "a state"}').decode("ascii")
    data["checksum"] = master.checkpoint_checksum(data)
    checkpoint_file.write_text(json.dumps(data))
    with pytest.raises(master.CheckpointError, match="the FMU refused its saved state") as err:
        master.run(sham(3.0), None, host="in-process", checkpoint=checkpoint_file, resume=True)
    assert str(checkpoint_file) in str(err.value)
    data["fmu_state"] = "not base64!"
    data["checksum"] = master.checkpoint_checksum(data)
    checkpoint_file.write_text(json.dumps(data))
    with pytest.raises(master.CheckpointError, match="fmu_state is not base64"):
        master.run(sham(3.0), None, host="in-process", checkpoint=checkpoint_file, resume=True)


def _write(path: Path, data) -> Path:
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda d: d | {"t": d["t"] + 1.0}, "checksum does not match"),  # content changed
        (lambda d: {k: v for k, v in d.items() if k != "checksum"}, "checksum does not match"),
        (lambda d: {k: v for k, v in d.items() if k != "traces_file"}, "keys missing"),
        (lambda d: [d], "keys missing"),
    ],
)
def test_a_changed_checkpoint_is_refused(a_checkpoint, tmp_path, damage, message):
    data = json.loads(a_checkpoint.read_text())
    bad = damage(data)
    if isinstance(bad, dict) and message == "keys missing":
        bad["checksum"] = master.checkpoint_checksum(bad)  # only a key is wrong
    path = _write(tmp_path / "checkpoint.json", bad)
    with pytest.raises(master.CheckpointError, match=message) as err:
        master.read_checkpoint(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(
    "content",
    [b"\xff\xfe not utf-8", b'{"t": 1', b"[" * 100_000 + b"]" * 100_000],
    ids=["not-utf-8", "not-json", "too-deep"],
)
def test_an_unreadable_checkpoint_is_refused_with_the_way_out(tmp_path, content):
    """Not UTF-8, not JSON, nested too deep for the parser: CheckpointError, not a crash;
    the way out names the .partial directory to delete when the file is in one."""
    for parent, way_out in (("out.partial", "delete"), ("elsewhere", "start the run afresh")):
        path = tmp_path / parent / "checkpoint.json"
        path.parent.mkdir()
        path.write_bytes(content)
        with pytest.raises(master.CheckpointError, match="not a readable checkpoint") as err:
            master.read_checkpoint(path)
        assert way_out in str(err.value)
        assert ("delete" in str(err.value)) == (parent == "out.partial")


def test_a_resumed_run_ends_as_the_uninterrupted_one(sham_run, checkpoint_file):
    """From the checkpoint of day 2: the G&R state, the reference and the rows restored, the
    third void computed again as the uninterrupted run did."""
    resumed = master.run(
        sham(3.0), None, host="in-process", checkpoint=checkpoint_file, resume=True
    )
    assert len(resumed.rows) == len(sham_run.rows)
    for a, b in zip(resumed.rows, sham_run.rows, strict=True):
        assert a.keys() == b.keys()
        for key, value in b.items():
            assert a[key] == (value if isinstance(value, str) else pytest.approx(value, rel=1e-9))
    assert resumed.reference == sham_run.reference


# ---------------------------------------------------------------------- traces
def test_a_traced_void_under_an_inflow_series_is_whole(bladder_fmu, tmp_path):
    """A piecewise-constant inflow moves the trigger away from the FMU's t_next_event: the
    trace still holds its void's fill and flow (issue 16), and the trace's time is relative
    to the trigger."""
    lines = ["time [h],flow [ml/day]"] + [
        f"{h},{0.84 * (1.5 if h % 2 else 0.6):.3f}" for h in range(60)
    ]
    (tmp_path / "q.csv").write_text("\n".join(lines) + "\n")
    path = tmp_path / "s.toml"
    path.write_text(
        scenario_text(
            "traced",
            sham_days=0.0,
            days=2.0,
            obstructed=False,
            tables='[inflow]\ncsv = "q.csv"\n',
            trace_days="[0.2]",
        )
    )
    result = master.run(scenario.load(path), bladder_fmu)
    assert list(result.traces) == [0.2]
    trace = result.traces[0.2]
    void = next(r for r in result.rows if r["phase"] == "void" and r["tau_days"] >= 0.2)
    times = [s["time"] for s in trace]
    assert times == sorted(times) and times[0] < -3600.0 and times[-1] > 0.0
    flow = [(a, b) for a, b in zip(trace, trace[1:], strict=False) if a["time"] >= 0.0]
    voided = sum(0.5 * (a["Q"] + b["Q"]) * (b["time"] - a["time"]) for a, b in flow)
    assert voided / ML == pytest.approx(void["void_volume_ml"], rel=0.02)
    assert max(s["Q"] for s in trace) / ML == pytest.approx(void["Q_max_ml_s"], rel=0.02)


def _edit(data: dict, path: tuple, value) -> dict:
    data = json.loads(json.dumps(data))
    where = data
    for p in path[:-1]:
        where = where[p]
    if value is DELETE:
        del where[path[-1]]
    else:
        where[path[-1]] = value
    return data


class _Delete:
    """The marker of a key to remove (its repr names it: test ids must be the same in every
    pytest-xdist worker, and an object()'s repr holds its address)."""

    def __repr__(self) -> str:
        return "DELETE"


DELETE = _Delete()
NAN, INF = math.nan, math.inf
T_END = 3.0 * DAY  # sham(3.0)
REFUSED = [
    (("t",), -1.0), (("t",), T_END + 1.0), (("t",), NAN), (("t",), "1"), (("t",), True),
    (("gr_state",), [1.5] * 10), (("gr_state",), [1.5] * 12), (("gr_state",), "x"),
    (("gr_state", 0), 0.0), (("gr_state", 9), -1.0), (("gr_state", 3), NAN),
    (("gr_state", 10), -1e-9), (("gr_state", 10), INF), (("gr_state", 10), None),
    (("reference",), [1.0, 2.0]), (("reference",), [1.0, 2.0, NAN]), (("reference",), "x"),
    (("reference",), [1.0, 2.0, 3.0, 4.0]),
    (("rows",), {}), (("rows",), [1]), (("traces",), {}), (("traces",), [[1.0]]),
    (("traces",), [[1.0, [], 2]]),
    (("master",), []), (("master", "chunk"), DELETE), (("master", "extra"), 1),
    (("master", "t_update"), NAN), (("master", "next_checkpoint"), INF),
    (("master", "t_update"), "0"),
    (("master", "chunk"), 0.0), (("master", "chunk"), -1.0), (("master", "chunk"), NAN),
    (("master", "changes_done"), 3), (("master", "changes_done"), -1),
    (("master", "changes_done"), 1.0),
    (("master", "pending_traces"), "x"), (("master", "pending_traces"), [NAN]),
    (("master", "pending_traces"), [1.0, "2"]), (("fmu_state",), 12),
]  # fmt: skip
ACCEPTED = [
    (("t",), 0.0), (("t",), T_END), (("t",), 1), (("gr_state", 10), 0.0),
    (("gr_state", 0), 1e-300), (("reference",), None), (("reference",), [1, 2.0, -3.0]),
    (("rows",), []), (("traces",), []), (("traces",), [[1.0, []]]),
    (("master", "changes_done"), 0), (("master", "changes_done"), 2),
    (("master", "chunk"), 1e-9), (("master", "t_update"), -5.0),
    (("master", "pending_traces"), []), (("master", "pending_traces"), [1, 2.5]),
]  # fmt: skip


@pytest.mark.parametrize("path, value", REFUSED, ids=lambda x: repr(x)[:30])
def test_a_checkpoint_value_out_of_its_range_is_refused(a_checkpoint, path, value):
    """The ranges the refusal states (a checksum does not prove the writer was sane)."""
    good = master.read_checkpoint(a_checkpoint)
    data = _edit(good, path, value)
    with pytest.raises(master.CheckpointError, match="not resumed") as err:
        master._check_checkpoint_values(data, T_END, a_checkpoint, tuple(good["master"]), changes=2)
    name = path[-1] if path[0] == "master" and path[-1] != "extra" else path[0]
    if value is not DELETE:
        assert str(name) in str(err.value)


@pytest.mark.parametrize("path, value", ACCEPTED, ids=lambda x: repr(x)[:30])
def test_a_checkpoint_value_on_the_edge_of_its_range_is_accepted(a_checkpoint, path, value):
    good = master.read_checkpoint(a_checkpoint)
    data = _edit(good, path, value)
    # the names the run's class checkpoints (the coupling scheme's own among them)
    master._check_checkpoint_values(data, T_END, a_checkpoint, tuple(good["master"]), changes=2)


def test_a_traced_void_is_whole_and_timed_from_its_trigger():
    """In-process, constant inflow: the trace of the first void triggered on or after each
    trace day holds the fill (at most 2 days of it) at zero flow, then the flow from time 0,
    whose integral is the void's volume (trapezoids over 0.05 s steps)."""
    result = master.run(replace(sham(3.0), trace_days=[0.5, 1.5]), None, host="in-process")
    assert sorted(result.traces) == [0.5, 1.5]
    voids = [r for r in result.rows if r["phase"] == "void"]
    for day, void in zip((0.5, 1.5), voids, strict=False):
        trace = result.traces[day]
        times = [s["time"] for s in trace]
        assert times == sorted(times) and -2.0 * DAY <= times[0] < -0.5 * DAY
        assert all(s["Q"] == 0.0 for s in trace if s["time"] < 0.0)
        flow = [s for s in trace if s["time"] >= 0.0]
        assert 0.0 <= flow[0]["time"] < 0.1 and len(flow) > 200
        voided = sum(0.5 * (a["Q"] + b["Q"]) * (b["time"] - a["time"])
                     for a, b in zip(flow, flow[1:], strict=False))  # fmt: skip
        assert voided / ML == pytest.approx(void["void_volume_ml"], rel=0.01)
        assert max(s["P"] for s in trace) == pytest.approx(void["P_max_Pa"], rel=0.01)


# ---------------------------------------------------------------------- the run's frame
def test_growth_law_takes_the_scenarios_rates_and_the_sets_set_point():
    """boo_gf1.toml's [growth] table (read here as TOML) and the sham set's lambda_m_h."""
    import tomllib

    from cmmg_fmu.parameters.sham import DEPOSITION

    growth = tomllib.loads((ROOT / "scenarios" / "boo_gf1.toml").read_text())["growth"]
    values = parameters.get("sham").values()
    law = master.growth_law(scenario.load(ROOT / "scenarios" / "boo_gf1.toml"), values)
    assert (law.alpha_c, law.alpha_m, law.beta_m) == (
        growth["alpha_c"], growth["alpha_m"], growth["beta_m"]
    )  # fmt: skip
    assert law.law == growth["law"] == "GF1"
    assert law.time_unit == growth["time_unit_days"] * DAY
    assert law.lambda_m_h == values["lambda_m_h"] == 1.5
    assert law.m_smc_max == math.inf  # no bound unless the scenario sets one
    assert law.deposition == DEPOSITION


def test_the_host_kinds_are_checked():
    sc = sham(1.0)
    with pytest.raises(ValueError, match="needs the path"):
        master.run(sc, None)  # host="fmu" without an FMU
    inflow = replace(sc, inflow={"csv": "q.csv"})
    with pytest.raises(ValueError, match="internal urethra only"):
        master.run(inflow, None, host="in-process")
    with pytest.raises(ValueError, match="internal urethra only"):
        master.run(replace(sc, urethra={"model": "linear"}), None, host="in-process")


def test_progress_reports_the_days_done():
    days = []
    master.run(sham(2.0), None, progress=days.append, host="in-process")
    assert days == sorted(days) and len(days) >= 2
    assert days[-1] == pytest.approx(2.0, abs=1e-9)  # days of real time, sham_days included
    assert 0.0 < days[0] <= 1.0 + 1e-3  # the first step ends at the first void (day 1)


def test_the_input_changes_come_on_their_days(tmp_path, monkeypatch):
    """An obstruction at tau = 0, a release back to the set's urethra and a later step (a
    second obstruction): each set on its day in the order of the days (recorded on the
    host), and the G&R reference is the last sham void's, frozen from tau = 0 on."""
    import cmmg_fmu.cosim.inprocess as inprocess

    changes, voids = [], []

    class Recording(inprocess.InProcessHost):
        def set(self, values):
            if "P_c" in values:
                changes.append((self.t / DAY, values["P_c"], values["alpha"]))
            super().set(values)

        def get(self, names):
            out = super().get(names)
            if "last_void.volume" in out:
                voids.append((self.t / DAY, out))
            return out

    monkeypatch.setattr(inprocess, "InProcessHost", Recording)
    path = tmp_path / "s.toml"
    path.write_text(
        scenario_text("steps", sham_days=2.5, days=2.0).replace(
            "alpha = 8.904e9\n", "alpha = 8.904e9\nsteps = [[1.0, 9000.0, 9.0e9]]\n"
            "release_day = 0.5\n"
        )
    )  # fmt: skip
    result = master.run(scenario.load(path), None, host="in-process")
    values = parameters.get("sham").values()
    sham_urethra = (values["P_c"], values["alpha"])
    assert [c for c in changes if c[0] == 0.0] == [(0.0, *sham_urethra)]  # the start
    later = [c for c in changes if c[0] > 0.0]
    assert [(p, a) for _, p, a in later] == [(8487.0, 8.904e9), sham_urethra, (9000.0, 9.0e9)]
    assert [d for d, _, _ in later] == pytest.approx([2.5, 3.0, 3.5], abs=1e-6 / DAY)
    assert 0.0 < result.rows[-1]["tau_days"] <= 2.0
    sham_voids = [r for r in result.rows if r["phase"] == "void" and r["tau_days"] <= 0.0]
    assert len(sham_voids) == 2
    # the FMU's own values of the two sham voids, as the master read them: identical voids
    # but for rounding (a few ulps apart), which exact comparisons still tell apart
    first, last = (v for t, v in voids if t <= 2.5)
    ref = result.reference
    drivers = ("last_void.volume", "last_void.Q_mean")
    assert all(first[k] != last[k] for k in drivers)  # else first and last look alike
    assert (ref.void_volume, ref.Q_mean) == tuple(last[k] for k in drivers)
    assert ref.contractile_range == last["last_void.lambda_m_F"] - last["last_void.lambda_m_V"]


def test_an_instance_the_caller_owns_is_reset_and_reused(bladder_fmu):
    """A sweep's worker runs many samples on one FMU instance: each run starts afresh
    (fmi2Reset) and gives the rows of a run on its own instance; the instance stays open."""
    from cmmg_fmu.cosim.host import FMUHost

    sc = sham(2.0)
    alone = master.run(sc, None, host="in-process").rows
    host = FMUHost(bladder_fmu, instance_name="reused")
    try:
        for _ in range(2):
            rows = master.run(sc, host).rows
            assert len(rows) == len(alone)
            for a, b in zip(rows, alone, strict=True):
                assert a["tau_days"] == pytest.approx(b["tau_days"], rel=1e-9)
                assert a["void_volume_ml"] == pytest.approx(b["void_volume_ml"], rel=1e-9)
        host.step(60.0)  # still open
    finally:
        host.close()


def test_checkpoints_come_every_2_days_and_5_seconds_apart(tmp_path, monkeypatch):
    """The first checkpoint at the first 2-day mark, later ones at 2-day marks at least
    CHECKPOINT_SECONDS of wall time apart: a 12-day sham run in-process takes well under
    5 s, so it writes one (every 2 days it would write 6, each encoding every row)."""
    import time

    saves = []
    save = master._Run.save_checkpoint

    def spy(self):
        saves.append((self.host.t / DAY, time.monotonic()))
        save(self)

    monkeypatch.setattr(master._Run, "save_checkpoint", spy)
    start = time.monotonic()
    master.run(sham(12.0), None, host="in-process", checkpoint=tmp_path / "checkpoint.json")
    elapsed = time.monotonic() - start
    assert saves and master.CHECKPOINT_DAYS <= saves[0][0] < master.CHECKPOINT_DAYS + 1.5
    gaps = [b[1] - a[1] for a, b in zip(saves[:-1], saves[1:], strict=True)]
    assert all(g >= master.CHECKPOINT_SECONDS for g in gaps), gaps
    if elapsed < master.CHECKPOINT_SECONDS:
        assert len(saves) == 1


def test_checkpoints_append_only_the_new_rows(tmp_path, monkeypatch):
    """Each checkpoint encodes only the rows since the last one (they were all encoded twice
    at every checkpoint): the rows file grows by appends, and what it held stays as it was."""
    monkeypatch.setattr(master, "CHECKPOINT_SECONDS", 0.0)
    path = tmp_path / "checkpoint.json"
    seen: list[bytes] = []
    save = master._Run.save_checkpoint

    def spy(self):
        save(self)
        seen.append(master.rows_path(path).read_bytes())

    monkeypatch.setattr(master._Run, "save_checkpoint", spy)
    rows = master.run(sham(7.0), None, host="in-process", checkpoint=path).rows
    assert len(seen) == 3  # days 2, 4, 6
    assert all(later.startswith(earlier) for earlier, later in itertools.pairwise(seen))
    assert len(seen[0]) < len(seen[1]) < len(seen[2])
    last = [json.loads(line) for line in seen[-1].splitlines()]
    assert last == rows[: len(last)]


def test_a_tail_left_by_a_killed_save_is_not_the_checkpoints(checkpoint_file, sham_run):
    """A save killed after appending rows but before replacing checkpoint.json leaves rows
    the checkpoint does not name: resume reads only its own and ends as the run does."""
    with master.rows_path(checkpoint_file).open("ab") as file:
        file.write(b'{"phase": "void", "half": ')
    resumed = master.run(
        sham(3.0), None, host="in-process", checkpoint=checkpoint_file, resume=True
    )
    assert resumed.rows == sham_run.rows


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda b: b[: len(b) // 2], "are not those the checkpoint recorded"),
        (lambda b: b.replace(b"1", b"2", 1), "are not those the checkpoint recorded"),
        (None, "cannot be read"),
    ],
    ids=["cut-short", "one-digit", "missing"],
)
def test_a_damaged_rows_file_is_refused(checkpoint_file, damage, message):
    rows_file = master.rows_path(checkpoint_file)
    if damage is None:
        rows_file.unlink()
    else:
        rows_file.write_bytes(damage(rows_file.read_bytes()))
    with pytest.raises(master.CheckpointError, match=message) as err:
        master.read_checkpoint(checkpoint_file)
    assert str(rows_file) in str(err.value) and "\n" not in str(err.value)
