"""Virtual DoE (issue 6) without YADE: spec validation, expansion, z, pressure relation and search,
resume and failure handling with a fake runner, collection, maps, report, yade-batch tables."""

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import params
from doe import expand, load_spec, run_point, run_sweep, zfactor
from doe import pressure as pr
from doe.backends import write_batch_table, write_manual_tables
from doe.maps import figure_6_10, interpolate
from doe.state import PointRun, point_complete, read_status
from doe.sweep import Progress
from launch.netcheck import is_loopback
from launch.process import YADE_PYTHON
from params import ParameterError
from runfolder.manifest import finished_manifest
from testdata.fake_runner import FakeRunner

ROOT = Path(__file__).resolve().parent.parent
TINY = ROOT / "params" / "doe" / "tiny.toml"
THESIS = ROOT / "params" / "doe" / "thesis.toml"


def write_spec(tmp_path, text: str, name="spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """
[doe]
name = "t"
description = "test"
source = "test"
[factors]
eps0_pct = [15, 22]
c_ccs_pct = [0, 5]
[tablet]
particles = 200
die_radius_mm = 0.25
[pressure]
prior = "params/doe/tiny_prior.csv"
"""


# --------------------------------------------------------------------------- spec


def test_thesis_spec_is_table_6_3():
    spec = load_spec(THESIS)
    assert spec.factors["eps0"] == pytest.approx((0.10, 0.15, 0.22))
    assert spec.factors["c_ccs"] == pytest.approx((0.0, 0.02, 0.05, 0.08))
    doe = params.load_doe("thesis")  # the same levels as params/formulations.toml's doe.thesis
    assert spec.factors["eps0"] == pytest.approx(doe.porosity) and spec.factors["c_ccs"] == pytest.approx(doe.c_ccs)
    pts = expand(spec)
    assert len(pts) == spec.n_points == 12
    assert len({p.id for p in pts}) == 12
    by = {p.id: p for p in pts}
    assert by["e15_c5"].info["formulation"] == "PH101_CCS5"
    assert by["e10_c0"].info["formulation"] == "PH101_e10"
    # thesis scale: the Table 5.4 rule at each point's porosity (Table 5.4: 11,117 / 10,426 / 9,720 spheres)
    for pid, n in (("e10_c0", 11117), ("e15_c0", 10426), ("e22_c0", 9720)):
        assert sum(by[pid].info["particles"].values()) == pytest.approx(n, rel=0.03)
    assert by["e15_c8"].info["particles"]["CCS"] == pytest.approx(2828, rel=0.03)
    # every point compacts then disintegrates, with the compaction folder as state and z given
    dis = by["e22_c8"].jobs[1]
    assert dis.script == "disintegrate.py" and dis.needs == {"state": "compaction"}
    assert dis.params["z"] == pytest.approx(0.01211) and dis.params["z_source"] == "given"
    assert dis.params["liquid_mode"] == "model" and dis.params["scheme"] == "quasistatic"


def test_tiny_spec_expands_to_four_tiny_points():
    spec = load_spec(TINY)
    pts = expand(spec)
    assert [p.id for p in pts] == ["e15_c0", "e15_c5", "e22_c0", "e22_c5"]
    for p in pts:
        comp = p.jobs[0].params
        assert sum(comp["n_particles"].values()) == 200 and comp["die_radius"] == pytest.approx(0.25e-3)
        assert "pressure" not in comp and p.jobs[0].search["target"] == p.factors["eps0"]
        assert comp["record_every"] == 250 and comp["voxel_box_shrink_d50"] == 0.5
    assert pts[1].jobs[0].params["n_particles"] == {"PH101": 169, "CCS": 31}


@pytest.mark.parametrize(
    "patch, key, fragment",
    [
        (("eps0_pct = [15, 22]", "eps0_pct = [15, 95]"), "factors.eps0_pct[1]", "out of range"),
        (("eps0_pct = [15, 22]", "eps0_pct = []"), "factors.eps0_pct", "non-empty list"),
        (("eps0_pct = [15, 22]", "eps0_pct = [15, 15]"), "factors.eps0_pct", "levels repeat"),
        (
            ("c_ccs_pct = [0, 5]", "c_ccs_pct = [0, 3]"),
            "factors.c_ccs_pct",
            "no PH101/CCS formulation with c_CCS = 3 %",
        ),
        (("c_ccs_pct = [0, 5]", "c_ccs_pct = [0, 5]\nporosity = [1]"), "factors.porosity", "unknown key"),
        (("particles = 200", "particles = 200\nscale = 0.1"), "tablet.particles", "either particles or scale"),
        (("die_radius_mm = 0.25", "die_radius_mm = -1"), "tablet.die_radius_mm", "out of range"),
        (('prior = "params/doe/tiny_prior.csv"', 'prior = "nowhere.csv"'), "pressure.prior", "file not found"),
        (
            ('prior = "params/doe/tiny_prior.csv"', 'prior = "params/doe/tiny_prior.csv"\nmethod = "guess"'),
            "pressure.method",
            "unknown value",
        ),
        (
            ('prior = "params/doe/tiny_prior.csv"', 'prior = "params/doe/tiny_prior.csv"\nbounds_MPa = [300, 100]'),
            "pressure.bounds_MPa",
            "low must be below high",
        ),
    ],
)
def test_spec_errors_name_file_key_value_and_range(tmp_path, patch, key, fragment):
    path = write_spec(tmp_path, BASE.replace(*patch))
    with pytest.raises(ParameterError) as err:
        load_spec(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg and fragment in msg and "allowed" in msg


@pytest.mark.parametrize(
    "extra, key, fragment",
    [
        ('[z]\nsource = "given"\n', "z.value", "needs a value"),
        ('[z]\nsource = "guess"\n', "z.source", "unknown value"),
        ('[z]\nsource = "calibrated"\n', "z.source", "Table 6.4 has no z"),
        ("[compaction]\npressure = 1e8\n", "compaction.pressure", "set by the DoE"),
        ('[compaction]\npressure_convention = "mean"\n', "pressure_convention = 'mean'", "unknown value"),
        ('[compaction]\ndem_params = "fitted"\n', "dem_params = 'fitted'", "unknown value"),
        ('[disintegration]\nstate = "x"\n', "disintegration.state", "set by the DoE"),
        ('[disintegration]\nliquid_mode = "power_law"\n', "disintegration.liquid_mode", "power laws exist only"),
        ("[disintegration]\nend_time = -1\n", "disintegration.end_time", "out of range"),
        ("[disintegration]\nno_such_knob = 1\n", "disintegration.no_such_knob", "unknown disintegrate.py parameter"),
        ("[disintegration]\nradius_step = -0.04\n", "radius_step = -0.04", "out of range"),
        ('[disintegration]\nrelax_max_steps = "many"\n', "relax_max_steps = 'many'", "expected"),
        ('[disintegration]\nscheme = "implicit"\n', "disintegration.scheme", "unknown value"),
        ('[compaction]\nout = "x y"\n', "compaction.out", "whitespace"),
        ("[run]\nthreads = 0\n", "run.threads", "out of range"),
    ],
)
def test_spec_errors_in_the_other_tables(tmp_path, extra, key, fragment):
    path = write_spec(tmp_path, BASE + extra)
    with pytest.raises(ParameterError) as err:
        load_spec(path)
    assert str(path) in str(err.value) and key in str(err.value) and fragment in str(err.value)


def test_spec_by_name_and_missing_file():
    assert load_spec("tiny").name == "tiny"
    with pytest.raises(ParameterError, match="file not found"):
        load_spec("/nonexistent/doe.toml")


def test_cli_rejects_a_bad_spec_before_running(tmp_path):
    path = write_spec(tmp_path, BASE.replace("eps0_pct = [15, 22]", "eps0_pct = [0.15]"))
    proc = subprocess.run(
        [sys.executable, "-m", "doe", "run", str(path), "--backend", "local", "--out", str(tmp_path / "never")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "factors.eps0_pct[0] = 0.15" in proc.stderr
    assert not (tmp_path / "never").exists()


def doe_run(tmp_path, spec_path, *extra):
    """``python -m doe run SPEC --backend local ... --out tmp/never``; the sweep folder must never appear."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "doe",
            "run",
            str(spec_path),
            "--backend",
            "local",
            *extra,
            "--out",
            str(tmp_path / "never"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize("workers", ["0", "-1", "two"])
def test_cli_refuses_workers_below_one_before_anything_runs(tmp_path, workers):
    proc = doe_run(tmp_path, write_spec(tmp_path, BASE), "--workers", workers)
    assert proc.returncode == 2 and "--workers" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "never").exists()


def test_cli_refuses_a_design_above_the_cap_unless_allowed(tmp_path):
    from doe.__main__ import MAX_POINTS

    levels = ", ".join(str(10 + 0.01 * k) for k in range(MAX_POINTS + 1))
    proc = doe_run(tmp_path, write_spec(tmp_path, BASE.replace("eps0_pct = [15, 22]", f"eps0_pct = [{levels}]")))
    assert proc.returncode == 2 and "--allow-large" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "never").exists()


def test_a_prior_outside_the_spec_folder_and_the_project_is_refused(tmp_path):
    path = write_spec(
        tmp_path, BASE.replace('prior = "params/doe/tiny_prior.csv"', 'prior = "../../../../../etc/passwd"')
    )
    with pytest.raises(ParameterError, match=r"pressure.prior = '../../../../../etc/passwd': a relative path outside"):
        load_spec(path)


def test_a_refused_prior_file_is_not_quoted(tmp_path):
    secret = tmp_path / "secret.csv"
    secret.write_text("the first line of a private file\nmore\n")
    path = write_spec(tmp_path, BASE.replace('prior = "params/doe/tiny_prior.csv"', f'prior = "{secret}"'))
    with pytest.raises(ParameterError, match="not a readable pressure-prior CSV") as err:
        load_spec(path)
    assert "private" not in str(err.value)
    # a relative prior beside the spec is found there
    (tmp_path / "mine.csv").write_text((ROOT / "params" / "doe" / "tiny_prior.csv").read_text())
    path = write_spec(tmp_path, BASE.replace('prior = "params/doe/tiny_prior.csv"', 'prior = "mine.csv"'))
    assert load_spec(path).pressure["prior"] == (tmp_path / "mine.csv").resolve()


# --------------------------------------------------------------------------- z


def test_z_auto_follows_tables_6_4_and_6_5():
    assert zfactor.resolve("auto", 0.15, 0.0) == (0.00993, "Table 6.4 PH101_e15")
    assert zfactor.resolve("auto", 0.10, 0.0)[0] == 0.00193
    assert zfactor.resolve("auto", 0.15, 0.08)[0] == 0.00376  # nominal 16 %, within 1 point
    z, src = zfactor.resolve("auto", 0.10, 0.05)
    assert z == 0.00163 and src.startswith("Table 6.5")
    # not tabulated: exponent method on the calibrated 15 % value (as Table 6.5 was made)
    z, src = zfactor.resolve("auto", 0.12, 0.05)
    b = math.log(0.00522 / 1.2293) / math.log(0.15)
    assert z == pytest.approx(1.2293 * 0.12**b) and "exponent method" in src
    z, src = zfactor.resolve("regression", 0.22, 0.0)
    assert z == pytest.approx(1.2293 * 0.22**2.5896) and "power law" in src
    assert zfactor.resolve("given", 0.1, 0.0, 0.004) == (0.004, "given")
    with pytest.raises(ValueError):
        zfactor.resolve("calibrated", 0.10, 0.05)


# --------------------------------------------------------------------------- pressure


def test_heckel_fit_and_inverse_are_exact_on_heckel_data():
    p = np.array([100e6, 200e6, 400e6])
    eps = np.exp(-(5e-9 * p + 0.9))
    rel = pr.fit_heckel(p, eps)
    assert rel.k == pytest.approx(5e-9) and rel.A == pytest.approx(0.9)
    assert rel.pressure_for(eps[1]) == pytest.approx(200e6)
    assert rel.porosity(300e6) == pytest.approx(math.exp(-(5e-9 * 300e6 + 0.9)))
    with pytest.raises(ValueError):
        pr.fit_heckel([1e8, 1e8], [0.2, 0.1])
    with pytest.raises(ValueError):
        pr.fit_heckel([1e8, 2e8], [0.1, 0.2])  # porosity rising with pressure


def test_family_relation_rules_on_the_validation_table():
    csv = ROOT / "docs" / "validation" / "compaction.csv"
    df = pd.read_csv(csv)
    ph = pr.family_relation("PH101_e15", csv, particles=3000)
    # the PH101 fit uses the reduced-scale rows (nearest particle count), three pressures
    rows = df[(df.c_ccs_pct == 0) & (df.particles < 5000)]
    ref = pr.fit_heckel(rows.pressure_MPa * 1e6, rows.simulated_porosity_pct / 100)
    assert (ph.k, ph.A) == pytest.approx((ref.k, ref.A))
    ccs5 = pr.family_relation("PH101_CCS5", csv, particles=3000)
    row = df[df.formulation == "PH101_CCS5"].iloc[0]
    assert ccs5.k == ph.k  # PH101 slope
    assert ccs5.porosity(row.pressure_MPa * 1e6) == pytest.approx(row.simulated_porosity_pct / 100)  # through its point


def test_prior_leave_one_out_on_tiny_prior_is_the_two_point_heckel_line():
    """Leave-one-out on the three 200-sphere PH101 15 % pressures: the fit to the other two is the Heckel
    line through them, ln(1/eps) linear in P, evaluated here in closed form.  (Its errors, -3.3, +2.1 and
    -4.2 porosity points at 105, 170 and 387 MPa, are why the search corrects the prior on each point's own
    compactions; docs/doe.md.)"""
    df = pr.read_prior(ROOT / "params" / "doe" / "tiny_prior.csv")
    ph = df[df.formulation == "PH101_e15"]
    assert len(ph) == 3
    for i in range(len(ph)):
        rest = ph.drop(ph.index[i])
        rel = pr.fit_heckel(rest.pressure_Pa, rest.porosity)
        (p1, p2), (e1, e2) = rest.pressure_Pa.to_numpy(), rest.porosity.to_numpy()
        p = ph.pressure_Pa.iloc[i]
        y = math.log(1 / e1) + (math.log(1 / e2) - math.log(1 / e1)) * (p - p1) / (p2 - p1)
        assert rel.porosity(p) == pytest.approx(math.exp(-y), rel=1e-9)


def _search(truth, target, rel, tol=0.005, max_n=6, bounds=(20e6, 1000e6)):
    hist = []
    while True:
        step = pr.next_pressure(hist, target, rel, tol, bounds, max_n)
        if step.done:
            return hist, step
        hist.append((step.pressure, truth(step.pressure)))


def test_search_converges_in_few_compactions_from_a_wrong_prior():
    truth = lambda p: math.exp(-(3.0e-9 * p + 1.2))  # noqa: E731 - the "tablet": another slope and intercept
    prior = pr.HeckelRelation(5e-9, 0.9)
    hist, step = _search(truth, 0.15, prior)
    assert step.status == "converged" and len(hist) <= 3
    assert abs(hist[step.best][1] - 0.15) <= 0.005
    # a Heckel "tablet" with the prior's slope: one correction step is exact
    truth2 = lambda p: math.exp(-(5e-9 * p + 1.1))  # noqa: E731
    hist, step = _search(truth2, 0.2, prior, tol=1e-6)
    assert len(hist) == 2 and hist[1][1] == pytest.approx(0.2)


def test_search_brackets_noisy_data_and_stops():
    # non-monotone noise of +-1.5 points on a power law: the search bisects inside the bracket
    truth = lambda p: 0.9 * (p / 1e6) ** -0.35 + 0.015 * math.sin(p / 3e6)  # noqa: E731
    hist, step = _search(truth, 0.18, pr.HeckelRelation(4e-9, 1.0), tol=0.003, max_n=8)
    assert step.done and step.best is not None
    ps = [p for p, _ in hist]
    assert len(set(ps)) == len(ps)  # never the same pressure twice
    # max_compactions is respected and the best attempt is accepted
    hist, step = _search(truth, 0.18, pr.HeckelRelation(4e-9, 1.0), tol=1e-9, max_n=2)
    assert len(hist) == 2 and step.status == "max_compactions"
    assert step.best == int(np.argmin([abs(e - 0.18) for _, e in hist]))
    # pressures stay in bounds even when the target is out of reach
    hist, step = _search(lambda p: 0.3, 0.1, pr.HeckelRelation(4e-9, 1.0), bounds=(50e6, 500e6))
    assert all(50e6 <= p <= 500e6 for p, _ in hist) and step.status in ("stalled", "max_compactions")


# --------------------------------------------------------------------------- sweep with a fake runner


def _calls(path):
    return [json.loads(line) for line in Path(path).read_text().splitlines()] if Path(path).exists() else []


def test_sweep_runs_collects_and_resumes_after_a_point_is_deleted(tmp_path):
    spec = load_spec(TINY)
    out = tmp_path / "sweep"
    calls = tmp_path / "calls.jsonl"
    runner = FakeRunner(calls_file=str(calls))
    res = run_sweep(spec, out, backend="local", workers=2, runner=runner, quiet=True)
    assert res["done"] == ["e15_c0", "e15_c5", "e22_c0", "e22_c5"] and not res["failed"] and not res["skipped"]
    first = _calls(calls)
    assert {c["script"] for c in first} == {"compact.py", "disintegrate.py"}
    assert sum(c["script"] == "disintegrate.py" for c in first) == 4
    df = pd.read_csv(res["results"])
    assert list(df.point) == ["e15_c0", "e15_c5", "e22_c0", "e22_c5"] and (df.status == "done").all()
    for col in (
        "eps0_target_pct",
        "c_ccs_pct",
        "pressure_MPa",
        "eps0_pct",
        "t_star_max",
        "t_max_s",
        "min_ps_over_ps0",
        "released_fraction_at_0.2s",
        "released_fraction_at_0.4s",
        "z",
    ):
        assert col in df and df[col].notna().all(), col
    assert (df.eps0_error_pct.abs() <= 1.0 + 1e-9).all()  # the spec's tolerance
    search = json.loads((out / "points" / "e15_c0" / "pressure_search.json").read_text())["compaction"]
    assert search[-1]["status"] == "converged" and len(search) - 1 == df.set_index("point").compactions["e15_c0"]
    # the disintegration got the accepted compaction as its state
    dman = finished_manifest(out / "points" / "e15_c0" / "disintegration")
    assert Path(dman["parameters"]["state"]).name == search[-1]["accepted"]

    # nothing to do the second time
    res2 = run_sweep(spec, out, backend="local", workers=2, runner=runner, quiet=True)
    assert res2["skipped"] == res["done"] and len(_calls(calls)) == len(first)
    # delete one point's folder: only that point runs again
    shutil.rmtree(out / "points" / "e22_c5")
    res3 = run_sweep(spec, out, backend="local", workers=2, runner=runner, quiet=True)
    new = _calls(calls)[len(first) :]
    assert new and all("/e22_c5/" in c["out"] for c in new)
    assert sorted(res3["skipped"]) == ["e15_c0", "e15_c5", "e22_c0"] and res3["done"] == res["done"]
    # an interrupted search resumes from its attempts: drop the disintegration and the last attempt
    p = out / "points" / "e15_c0"
    attempts = sorted(p.glob("compaction_*/manifest.json"))
    shutil.rmtree(p / "disintegration")
    attempts[-1].unlink()
    n_before = len(_calls(calls))
    run_sweep(spec, out, backend="local", workers=1, runner=runner, quiet=True)
    again = _calls(calls)[n_before:]
    assert [Path(c["out"]).name for c in again] == [attempts[-1].parent.name, "disintegration"]
    log = (out / "progress.log").read_text()
    assert "4/4 done" in log and "running" in log and "failed" in log and "ETA" in log


def test_a_broken_point_fails_with_its_log_and_the_others_finish(tmp_path):
    spec = load_spec(TINY)
    points = expand(spec)
    points[2].jobs[1].params["fw_policy"] = "FAIL"  # the fake runner fails this job
    out = tmp_path / "sweep"
    res = run_sweep(spec, out, backend="local", workers=2, runner=FakeRunner(), points=points, quiet=True)
    assert res["failed"] == ["e22_c0"] and res["done"] == ["e15_c0", "e15_c5", "e22_c5"]
    st = read_status(out / "points" / "e22_c0")
    assert st["state"] == "failed" and st["job"] == "disintegration" and st["returncode"] == 3
    assert Path(st["log"]).exists() and "broken on purpose" in st["log_tail"]
    df = pd.read_csv(out / "results.csv").set_index("point")
    assert df.status["e22_c0"] == "failed" and "exit code 3" in df.error["e22_c0"] and df.log["e22_c0"] == st["log"]
    assert np.isfinite(df.pressure_MPa["e22_c0"])  # its compaction finished
    fails = pd.read_csv(out / "failures.csv")
    assert list(fails.point) == ["e22_c0"] and fails.log[0] == st["log"]
    # the next sweep (fixed) retries only the failed point, reusing its compaction
    calls = tmp_path / "calls.jsonl"
    res2 = run_sweep(spec, out, backend="local", workers=2, runner=FakeRunner(calls_file=str(calls)), quiet=True)
    assert res2["failed"] == [] and [Path(c["out"]).name for c in _calls(calls)] == ["disintegration"]


def test_point_runner_is_generic_and_records_runner_crashes(tmp_path):
    spec = load_spec(TINY)
    p = expand(spec)[0]

    def crash(script, params, workdir, threads, timeout):
        raise RuntimeError("no yade here")

    r = run_point(p, tmp_path, runner=crash)
    assert r["state"] == "failed" and "exit code -1" in r["error"]
    assert "RuntimeError: no yade here" in Path(r["log"]).read_text()
    assert not point_complete(p, tmp_path)
    r = run_point(p, tmp_path, runner=FakeRunner())
    assert r["state"] == "done" and point_complete(p, tmp_path)
    assert run_point(p, tmp_path, runner=crash)["skipped"]


def test_a_manifest_without_results_is_not_valid(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"kind": "compaction"}))
    assert finished_manifest(tmp_path) is None
    (tmp_path / "manifest.json").write_text("{not json")
    assert finished_manifest(tmp_path) is None
    (tmp_path / "manifest.json").write_text(json.dumps({"kind": "compaction", "results": {}}))
    assert finished_manifest(tmp_path) is not None


def test_progress_counts_and_eta(tmp_path):
    pg = Progress(tmp_path, ["a", "b", "c", "d"], slots=2, quiet=True)
    assert pg.eta_s() is None
    pg.set("a", "running")
    pg.set("a", "done", wall_s=10.0)
    pg.set("b", "failed", wall_s=30.0)
    pg.set("c", "running")
    assert pg.counts() == {"queued": 1, "running": 1, "done": 1, "failed": 1}
    assert pg.eta_s() == pytest.approx(20.0 * 1.5 / 2)
    line = (tmp_path / "progress.log").read_text().splitlines()[-1]
    assert "1/4 done, 1 running, 1 failed, 1 queued |  50.0 % | ETA      15 s" in line
    assert json.loads((tmp_path / "progress.json").read_text())["failed"] == 1


def test_dask_local_cluster_with_fake_runner_listens_on_loopback_only(tmp_path):
    """The Dask backend end to end (no YADE): two local workers, one broken point, loopback sockets only."""
    from launch.netcheck import ListenWatcher

    spec = load_spec(TINY)
    points = expand(spec)
    points[1].jobs[0].params["formulation"] = "FAIL"
    with ListenWatcher(os.getpid(), 0.3) as w:
        res = run_sweep(
            spec, tmp_path / "s", backend="dask", workers=2, runner=FakeRunner(delay=0.2), points=points, quiet=True
        )
    assert res["failed"] == ["e15_c5"] and len(res["done"]) == 3
    assert w.seen and w.exposed() == [], w.exposed()
    assert "[dask] scheduler tcp://127.0.0.1:" in (tmp_path / "s" / "progress.log").read_text()


# --------------------------------------------------------------------------- maps and report


def test_interpolation_reproduces_points_and_does_not_extrapolate():
    x = np.array([0, 0, 0, 5, 5, 5, 8, 8, 8], float)
    y = np.array([10, 15, 22] * 3, float)
    v = 2 + 0.3 * x - 0.1 * y
    xi, yi = np.linspace(0, 8, 17), np.linspace(10, 22, 13)
    Z = interpolate(x, y, v, xi, yi)
    X, Y = np.meshgrid(xi, yi)
    assert np.allclose(Z, 2 + 0.3 * X - 0.1 * Y, atol=1e-6)  # cubic reproduces a linear field
    # a missing corner leaves a hole, not an invented value
    Z = interpolate(x[1:], y[1:], v[1:], xi, yi)
    assert np.isnan(Z[0, 0]) and np.isfinite(Z[-1, -1])
    assert np.isnan(interpolate([], [], [], xi, yi)).all()


def test_figure_and_report_from_a_fake_sweep(tmp_path):
    from doe.maps import maps_for_sweep
    from doe.report import build_report

    spec = load_spec(TINY)
    points = expand(spec)
    points[3].jobs[0].params["formulation"] = "FAIL"
    out = tmp_path / "s"
    run_sweep(spec, out, backend="local", workers=2, runner=FakeRunner(), points=points, quiet=True)
    pngs = maps_for_sweep(out)
    assert [p.name for p in pngs] == ["fig_6_10.png"] and pngs[0].stat().st_size > 10000
    grid = pd.read_csv(out / "fig_6_10_grid.csv")
    assert {"c_ccs_pct", "eps0_pct", "t_star_max", "min_ps_over_ps0"} <= set(grid.columns)
    page = build_report(out).read_text()
    assert "data:image/png;base64," in page and "Failed points" in page and "e22_c5" in page and "exit code 3" in page
    # CLI collect does the same
    proc = subprocess.run([sys.executable, "-m", "doe", "collect", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (out / "report.html").exists() and (out / "results.csv").exists()


def test_figure_6_10_with_one_level_per_axis(tmp_path):
    df = pd.DataFrame(
        {
            "status": ["done"],
            "c_ccs_pct": [5.0],
            "eps0_target_pct": [15.0],
            "t_star_max": [0.3],
            "min_ps_over_ps0": [0.8],
        }
    )
    png = figure_6_10(df, tmp_path / "f.png")
    import matplotlib.image

    img = matplotlib.image.imread(png)  # a real image (one level per axis must not break the colour maps)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100 and float(img[..., :3].std()) > 0


# --------------------------------------------------------------------------- yade-batch pieces


def test_batch_table_format_and_manual_tables(tmp_path):
    t = write_batch_table(
        tmp_path / "a.table",
        [
            ("p1/c.job/yade", {"b": 1.5, "a": "x", "n": {"PH101": 3}}),
            ("p2/c.job/yade", {"b": 2, "a": "y", "n": {"PH101": 4}}),
        ],
        comment="hello",
    )
    lines = t.read_text().splitlines()
    assert lines[0] == "# hello" and lines[1] == "description a b n"
    assert lines[2] == "p1/c.job/yade 'x' 1.5 {\"PH101\":3}"
    with pytest.raises(ValueError):
        write_batch_table(tmp_path / "b.table", [("a", {"x": 1}), ("b", {"y": 1})])
    spec = load_spec(THESIS)
    paths = write_manual_tables(spec, expand(spec), "runs/doe_thesis", tmp_path)
    assert [p.name for p in paths] == ["doe_thesis_compaction.table", "doe_thesis_disintegration.table"]
    comp = [ln for ln in paths[0].read_text().splitlines() if not ln.startswith("#")]
    assert len(comp) == 13 and "pressure" in comp[0].split()
    dis = [ln for ln in paths[1].read_text().splitlines() if not ln.startswith("#")]
    assert "'runs/doe_thesis/points/e10_c0/compaction_1'" in dis[1]


def test_committed_manual_tables_are_up_to_date(tmp_path):
    for name in ("thesis", "tiny"):
        spec = load_spec(name)
        for p in write_manual_tables(spec, expand(spec), f"runs/doe_{name}", tmp_path):
            committed = ROOT / "params" / "batch" / p.name
            assert committed.read_text() == p.read_text(), f"regenerate with `python -m doe tables {name}`"


def test_loopback_launcher_rebinds_every_server(tmp_path):
    """launch/loopback.py turns ('', port) binds into 127.0.0.1: yade-batch's HTTPServer, yade's prompt
    (ThreadingTCPServer) and XMLRPC server; yade-batch jobs are routed through it (stand-in programs)."""
    fake = tmp_path / "fake-prog"
    fake.write_text(
        "import socketserver, sys\nfrom http.server import HTTPServer, BaseHTTPRequestHandler\n"
        "from xmlrpc.server import SimpleXMLRPCServer\n"
        "a = HTTPServer(('', 0), BaseHTTPRequestHandler).server_address[0]\n"
        "b = socketserver.ThreadingTCPServer(('', 0), socketserver.BaseRequestHandler).server_address[0]\n"
        "c = SimpleXMLRPCServer(('', 0), logRequests=False).server_address[0]\n"
        "print(a, b, c, __builtins__.__name__, '|', ' '.join(sys.argv[1:]))\n"
    )
    launcher = ROOT / "launch" / "loopback.py"
    env = {**os.environ, "DOE_YADE_BATCH": str(fake), "DOE_YADE": str(fake)}
    proc = subprocess.run(
        [YADE_PYTHON, str(launcher), "yade-batch", "-j", "2", "t.table"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    addrs, args = proc.stdout.split("|")
    assert addrs.split() == ["127.0.0.1", "127.0.0.1", "127.0.0.1", "builtins"]
    args = args.split()
    assert args[0] == "--executable" and args[2:4] == [str(launcher), "yade"] and args[-3:] == ["-j", "2", "t.table"]
    proc = subprocess.run(
        [YADE_PYTHON, str(launcher), "yade", "-n", "-x", "s.py"], env=env, capture_output=True, text=True
    )
    assert proc.stdout.split("|")[1].split() == ["-n", "-x", "s.py"]
    assert subprocess.run([YADE_PYTHON, str(launcher), "nothing"], capture_output=True).returncode == 2


def test_is_loopback():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("127.0.0.53")
    assert not is_loopback("0.0.0.0") and not is_loopback("::") and not is_loopback("*") and not is_loopback("10.0.0.5")


def test_point_run_replay_uses_disk_only(tmp_path):
    """A fresh PointRun knows only what is on disk: none -> the first compaction at the prior's pressure;
    a finished compaction on target written there -> it is accepted and the disintegration comes next."""
    spec = load_spec(TINY)
    p = expand(spec)[0]
    run = PointRun(p, tmp_path)
    t = run.next_task()
    assert t.folder == "compaction_1" and t.params["pressure"] == pytest.approx(p.info["pressure_prior_Pa"])
    # the compaction lands on target (a manifest on disk, as compact.py writes it)
    t.out.mkdir(parents=True)
    target = next(j.search["target"] for j in p.jobs if j.search is not None)
    man = {"kind": "compaction", "parameters": dict(t.params), "results": {"porosity_voxel_final": target}}
    (t.out / "manifest.json").write_text(json.dumps(man))
    replay = PointRun(p, tmp_path)  # a new process: nothing in memory
    nxt = replay.next_task()
    assert nxt is not None and nxt.folder != "compaction_1" and nxt.params["state"] == str(t.out)
    assert replay.accepted and list(replay.accepted.values()) == [t.out]
    # the same manifest with other parameters is not this attempt: the compaction runs again
    man["parameters"]["pressure"] = 2 * t.params["pressure"]
    (t.out / "manifest.json").write_text(json.dumps(man))
    again = PointRun(p, tmp_path).next_task()
    assert again.folder == "compaction_1"


def test_a_doe_on_the_calibrated_luding_set(tmp_path):
    """[compaction] dem_params = "calibrated" reaches every point's compaction (validated at spec load)."""
    pts = expand(load_spec(write_spec(tmp_path, BASE + '[compaction]\ndem_params = "calibrated"\n')))
    assert {p.jobs[0].params["dem_params"] for p in pts} == {"calibrated"}


def test_a_second_sweep_into_a_folder_a_live_sweep_holds_is_refused(tmp_path):
    from runfolder.lock import RunFolderBusy, owned

    spec = load_spec(TINY)
    out = tmp_path / "sweep"
    with owned(out, "sweep"):  # another sweep process holds it (here: this one)
        with pytest.raises(RunFolderBusy, match="sweep .* is writing this run folder"):
            run_sweep(spec, out, backend="local", workers=1, runner=FakeRunner(), quiet=True)
    assert not (out / "points").exists()  # nothing of the second sweep was written
    res = run_sweep(spec, out, backend="local", workers=2, runner=FakeRunner(), quiet=True)
    assert len(res["done"]) == 4 and not (out / ".lock").exists()


BLENDS = ROOT / "params" / "doe" / "blends_tiny.toml"


def test_the_general_factors_expand_to_blends_with_their_own_formulation_files():
    from doe.points import expand

    spec = load_spec(BLENDS)
    pts = {p.id: p for p in expand(spec)}
    assert sorted(pts) == ["e18_CCS-5_PH102-0", "e18_CCS-5_PH102-10", "e18_SSG-5_PH102-0", "e18_SSG-5_PH102-10"]
    p = pts["e18_SSG-5_PH102-10"]
    assert p.info["components"] == {"SSG": 0.05, "PH102": 0.1, "PH101": 0.85}
    assert p.jobs[0].params["formulation_file"] == "formulation.toml" and "formulation" not in p.jobs[0].params
    assert 'components = { "SSG" = 5, "PH102" = 10, "PH101" = 85 }' in p.info["formulation_toml"]
    assert p.factors["c_ccs"] == 0.0 and pts["e18_CCS-5_PH102-0"].factors["c_ccs"] == pytest.approx(0.05)
    assert p.jobs[1].params["z"] == 0.005 and p.jobs[1].params["z_source"] == "given"
    assert load_spec(TINY).factors.keys() == {"eps0", "c_ccs"}  # Table 6.3's specs are untouched


@pytest.mark.parametrize(
    "patch, key, fragment",
    [
        (("eps0_pct = [18]", "eps0_pct = [18]\nc_ccs_pct = [5]"), "factors.disintegrant", "given with c_ccs_pct"),
        (('disintegrant = ["CCS", "SSG"]', 'disintegrant = ["CCS", "XYZ"]'), "factors.disintegrant[1]", "XYZ"),
        (("fraction_pct = { PH102 = [0, 10] }", "fraction_pct = { PH102 = [0, 96] }"), "factors", "no main material"),
        (("fraction_pct = { PH102 = [0, 10] }", "fraction_pct = { SSG = [0, 10] }"), "factors.fraction_pct.SSG", ""),
        (('source = "given"\nvalue = 0.005', 'source = "regression"'), "z.source", "no z regression or table covers"),
    ],
)
def test_general_factor_errors_name_the_key(tmp_path, patch, key, fragment):
    text = BLENDS.read_text()
    assert patch[0] in text
    p = write_spec(tmp_path, text.replace(*patch))
    with pytest.raises(ParameterError) as exc:
        load_spec(p)
    assert f"{key} = " in str(exc.value) and fragment in str(exc.value) and "allowed" in str(exc.value)
