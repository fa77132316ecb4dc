"""A tiny die (250 spheres) pressed by yade_scripts/compact.py: target reached, curve, unloading, outputs."""

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import params
from launch.process import LOOPBACK, YADE_PYTHON

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "yade_scripts" / "compact.py"
N = 250


def run_yade(args, table_line: str, tmp: Path, name="t.table"):
    table = tmp / name
    header, values = table_line
    table.write_text(header + "\n" + values + "\n")
    env = {**os.environ, "YADE_BATCH": f"{table}:2"}
    return subprocess.run(
        [YADE_PYTHON, str(LOOPBACK), "yade", "-n", "-x", *args],
        cwd=tmp,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def compact_tiny(tmp: Path, formulation: str, counts: str, curve_resolution: int, seed: int) -> Path:
    """Press a tiny die (radius 0.25 mm) with compact.py; ``counts`` as a table value, e.g. '{"PH101":250}'."""
    out = tmp / "run"
    line = (
        (
            "formulation n_particles die_radius out record_every check_every voxel_box_shrink_d50 "
            "curve_voxel_resolution seed"
        ),
        f'"{formulation}" {counts} 0.25e-3 "{out}" 250 50 0.5 {curve_resolution} {seed}',
    )
    proc = run_yade([str(SCRIPT)], line, tmp)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return compact_tiny(tmp_path_factory.mktemp("compact"), "PH101_e15", f'{{"PH101":{N}}}', 50, 3)


@pytest.mark.yade
def test_outputs_exist(run):
    for name in ("state.xml", "snapshot.npz", "compaction.csv", "manifest.json", "log.txt"):
        assert (run / name).stat().st_size > 0
    log = (run / "log.txt").read_text()
    assert "ETA" in log and "%" in log and "inertial number" in log


@pytest.mark.yade
def test_target_pressure_reached_and_porosity_falls_while_loading(run):
    man = json.loads((run / "manifest.json").read_text())
    target = man["parameters"]["pressure"]
    curve = pd.read_csv(run / "compaction.csv")
    assert {
        "time_s",
        "z_upper_m",
        "z_lower_m",
        "force_upper_N",
        "force_lower_N",
        "pressure_upper_Pa",
        "pressure_lower_Pa",
        "porosity_voxel",
        "porosity_cylinder",
    } <= set(curve.columns)
    assert man["results"]["peak_pressure_reported_Pa"] >= target
    load = curve[curve.phase == "load"]
    assert len(load) >= 5
    assert np.all(np.diff(load.porosity_cylinder.to_numpy()) < 0)
    # voxel porosity: monotone once the bed carries load (at the very start the loose bed still rearranges)
    loaded = load[load.pressure_reported_Pa >= 0.05 * target]
    vox = loaded.porosity_voxel.dropna().to_numpy()
    assert len(vox) >= 3 and np.all(np.diff(vox) < 0)
    # double-punch pressing: each punch carries its share of the summed target when loading stopped
    # (about half each in the validation runs: 86.4 and 85.8 MPa of 170; a tiny bed is less even)
    last = curve[curve.phase == "load"].iloc[-1]
    assert min(last.pressure_upper_Pa, last.pressure_lower_Pa) > 0.3 * target


@pytest.mark.yade
def test_unloading_ends_with_no_force_on_the_lower_punch(run):
    man = json.loads((run / "manifest.json").read_text())
    p = man["parameters"]
    area = np.pi * p["die_radius"] ** 2
    f_target = p["pressure"] * area / 2
    curve = pd.read_csv(run / "compaction.csv")
    unload = curve[curve.phase == "unload"]
    assert unload.force_lower_N.iloc[0] > 0.1 * f_target  # unloading starts from the peak
    # the lower punch stops once it carries (almost) no force; the recorded curve shows that moment
    stop = man["results"]["lower_punch_force_at_stop_N"]
    assert stop is not None and stop <= p["unload_force_fraction"] * f_target
    assert np.isclose(unload.force_lower_N, stop).any()
    assert man["results"]["steps_per_phase"]["unload"] > 0
    assert 0.0 < man["results"]["porosity_voxel_final"] < 0.5
    assert man["dem_steps"] > 0 and man["wall_s"] > 0
    assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", man["git_commit"]), man["git_commit"]  # a clone: never "unknown"


@pytest.mark.yade
def test_snapshot_round_trips_with_real_masses(run):
    snap = np.load(run / "snapshot.npz")
    assert snap["position_m"].shape == (N, 3) and snap["radius_m"].shape == (N,)
    assert list(snap["material_names"]) == ["PH101"]
    pairs = snap["contact_pair"]
    assert pairs.shape[1] == 2 and pairs.size > 0 and pairs.max() < N
    assert snap["contact_normal_force_N"].shape == (len(pairs), 3) and snap["contact_overlap_m"].shape == (len(pairs),)
    rho = params.load_material("PH101").true_density
    assert np.allclose(snap["mass_kg"], 4 / 3 * np.pi * snap["radius_m"] ** 3 * rho, rtol=1e-9)


@pytest.mark.yade
def test_saved_state_reloads_with_the_same_particles(run, tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import json\n"
        "from yade import O\n"
        "from yade.wrapper import Sphere\n"
        f"O.load({str(run / 'state.xml')!r})\n"
        "s = [b for b in O.bodies if isinstance(b.shape, Sphere)]\n"
        "json.dump({'n': len(s), 'r': [b.shape.radius for b in s], 'z': [b.state.pos[2] for b in s]}, "
        f"open({str(tmp_path / 'probe.json')!r}, 'w'))\n"
    )
    proc = subprocess.run(
        [YADE_PYTHON, str(LOOPBACK), "yade", "-n", "-x", str(probe)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = json.loads((tmp_path / "probe.json").read_text())
    snap = np.load(run / "snapshot.npz")
    assert got["n"] == N
    assert np.allclose(got["r"], snap["radius_m"], rtol=0, atol=0)
    assert np.allclose(got["z"], snap["position_m"][:, 2], rtol=0, atol=0)


@pytest.mark.yade
def test_bad_parameters_fail_before_anything_is_built(tmp_path):
    out = tmp_path / "never"
    proc = run_yade([str(SCRIPT)], ("formulation pressure_convention out", f'"PH101_e15" "mean" "{out}"'), tmp_path)
    assert proc.returncode == 2
    assert "pressure_convention = 'mean': unknown value; allowed: one of ['sum', 'punch']" in proc.stderr
    assert "t.table:2" in proc.stderr
    assert not out.exists()


@pytest.mark.yade
def test_two_materials_equal_time_scales_and_real_masses_saved(tmp_path):
    """CCS spheres are smaller: with equal_time_scales their density is scaled further while pressing,
    so the time step is the main material's; the saved state has every material's true density."""
    out = compact_tiny(tmp_path, "PH101_CCS8", '{"PH101":180,"CCS":60}', 0, 4)
    man = json.loads((out / "manifest.json").read_text())
    scale = man["results"]["density_scale_per_material"]
    snap = np.load(out / "snapshot.npz")
    r, k = snap["radius_m"], snap["material_index_of_body"]
    names = list(snap["material_names"])
    rho = np.array([params.load_material(m).true_density for m in names])
    mass = 4 / 3 * np.pi * r**3 * rho[k]
    main, ccs = names.index("PH101"), names.index("CCS")
    assert scale["PH101"] == man["parameters"]["density_scale"]
    # the smallest CCS sphere, scaled, weighs what the smallest PH101 sphere does, scaled
    assert scale["CCS"] * mass[k == ccs].min() == pytest.approx(scale["PH101"] * mass[k == main].min(), rel=1e-9)
    kp = man["parameters"]["kp"]
    assert man["results"]["dt_s"] == pytest.approx(
        man["parameters"]["dt_safety"] * np.sqrt(scale["PH101"] * mass[k == main].min() / kp), rel=1e-9
    )
    assert np.allclose(snap["mass_kg"], mass, rtol=1e-9)


REFERENCE = ROOT / "tests" / "data" / "thesis_tiny_compact.npz"
"""A 220-sphere PH101 + CCS compact made by commit 4d6b763, before named Luding sets existed (thesis parameters)."""


@pytest.mark.yade
def test_thesis_parameters_reproduce_the_stored_compact_bit_for_bit(tmp_path):
    """dem_params = "thesis" (the default) builds the same materials as before: every sphere ends where it did.

    Exact equality holds for the same YADE build on one thread (DEM is deterministic there); the
    stored reference was made with Debian's yade 2023.02a, the version `make` installs.
    """
    from launch.process import run_script
    from testdata.tiny_compact import THESIS_TINY

    p = {
        **THESIS_TINY,
        "out": str(tmp_path / "run"),
        # the numerics the reference was made with (the defaults until issue 19): the test is about the materials
        "dt_safety": 0.3,
        "load_inertial_number": 0.008,
        "max_inertial_number": 0.01,
        "unload_clearance": "all",
    }
    res = run_script("compact.py", p, tmp_path / "job")
    assert res.returncode == 0, res.stdout_path.read_text()[-2000:]
    ref, new = np.load(REFERENCE), np.load(tmp_path / "run" / "snapshot.npz")
    assert int(new["iteration"]) == int(ref["iteration"]) == 10250
    for key in ("position_m", "radius_m", "contact_overlap_m"):
        assert np.array_equal(new[key], ref[key]), key
    man = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert man["parameters"]["dem_params"] == "thesis" and man["parameters"]["luding"]["CCS"]["kp"] == 1.4e5
    r = man["results"]
    # the reduced-radius overlap of the stored contacts, and the in-tablet porosity beside the box's
    assert r["mean_overlap_over_radius_final"] == pytest.approx(
        float(
            np.mean(
                ref["contact_overlap_m"]
                / (
                    2
                    * np.prod(ref["radius_m"][new["contact_pair"]], axis=1)
                    / ref["radius_m"][new["contact_pair"]].sum(axis=1)
                )
            )
        ),
        rel=1e-12,
    )
    assert r["porosity_in_cylinder_final"] == pytest.approx(
        (r["porosity_voxel_final"] - r["box_outside_fraction"]) / (1 - r["box_outside_fraction"]), rel=1e-12
    )
    assert 0 < r["box_outside_fraction"] < 0.5  # a 0.25 mm tablet's box, shrunk by 0.5 D50 only, has corners outside it


def test_a_second_compaction_into_a_folder_being_written_is_refused(tmp_path):
    """Run-folder ownership (runfolder.lock): while one compaction writes ``out``, a second exits 2 at once; a
    finished one is refused too, unless ``overwrite=1``, which moves it aside."""
    import threading
    import time as clock

    from launch.process import run_script

    out = tmp_path / "run"
    p = dict(formulation="PH101_e22", n_particles={"PH101": 400}, die_radius=0.3e-3, out=str(out), seed=3)
    first = {}
    worker = threading.Thread(target=lambda: first.update(res=run_script("compact.py", p, tmp_path / "a")))
    worker.start()
    for _ in range(600):  # the lock appears once the first has validated its parameters
        if (out / ".lock").exists() or not worker.is_alive():
            break
        clock.sleep(0.1)
    second = run_script("compact.py", p, tmp_path / "b")
    worker.join()
    assert first["res"].returncode == 0
    assert second.returncode == 2
    assert "is writing this run folder" in second.stdout_path.read_text()
    assert not (out / ".lock").exists()  # released at exit
    # a finished run is not overwritten: exit 2 and nothing touched; overwrite=1 moves it aside whole first
    before = {f.name: f.read_bytes() for f in out.iterdir() if f.is_file()}
    third = run_script("compact.py", p, tmp_path / "c")
    assert third.returncode == 2
    assert "a finished run is already there" in third.stdout_path.read_text()
    assert {f.name: f.read_bytes() for f in out.iterdir() if f.is_file()} == before
    fourth = run_script("compact.py", dict(p, overwrite=1), tmp_path / "d")
    assert fourth.returncode == 0, fourth.stdout_path.read_text()[-2000:]
    (aside,) = tmp_path.glob("run.replaced-*")
    assert {f.name: f.read_bytes() for f in aside.iterdir() if f.is_file()} == before
    assert "is now" in (out / "log.txt").read_text() and (out / "manifest.json").exists()
    # the manifest names the checksums of the outputs; a damaged state makes the run unfinished for reuse
    from runfolder.manifest import finished_with, manifest_problem

    named = json.loads((out / "manifest.json").read_text())["files"]
    assert {"state.xml", "snapshot.npz", "compaction.csv"} <= set(named)
    assert finished_with(out, {"seed": 3}) is not None
    (out / "state.xml").write_text("<truncated")
    assert "state.xml has another size" in manifest_problem(out) and finished_with(out, {"seed": 3}) is None


@pytest.mark.yade
def test_a_low_pressure_tablet_settles_after_ejection_as_fast_as_a_high_pressure_one(tmp_path):
    """Issue 19: a 600-sphere tablet pressed at 100-125 MPa once relaxed to the 200,000-step cap after ejection
    (13 min instead of 1). The bulk kinetic-energy test ends the relaxation once all motion but a rigid drift and
    the rattlers has died out: pressed at 100 MPa, a tiny tablet settles by the criterion within a few thousand
    steps, as at the formulation's 162 MPa (runs of 600 spheres at 100/110/125/160 MPa: 650-1150 relax steps)."""
    from launch.process import run_script
    from runfolder.manifest import load_manifest

    steps = {}
    for mpa in (100, 162):
        out = tmp_path / f"p{mpa}"
        p = dict(
            formulation="PH101_e15",
            n_particles={"PH101": N},
            die_radius=0.25e-3,
            pressure=mpa * 1e6,
            out=str(out),
            voxel_box_shrink_d50=0.5,
            curve_voxel_resolution=0,
            seed=3,
        )
        res = run_script("compact.py", p, tmp_path / f"p{mpa}.job")
        assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
        r = load_manifest(out, required=True)["results"]
        assert r["relax_settled"] is True and r["relax_settled_by"] in ("bulk", "total")
        steps[mpa] = r["steps_per_phase"]["relax"]
    assert steps[100] <= 5000 and steps[162] <= 5000


@pytest.mark.yade
def test_a_killed_compaction_resumes_from_its_checkpoint_to_the_same_tablet(tmp_path):
    """Issue 23: compaction checkpoints (every checkpoint_every_s of wall time) and resume=1 continues from the
    newest good one.  Killed (SIGKILL) mid-way, then resumed, it ends with the tablet of the uninterrupted run;
    a resume with another physical parameter is refused."""
    import signal
    import time as clock

    from launch.process import run_script, write_table, yade_command
    from runfolder.checkpoint import latest_checkpoint
    from runfolder.manifest import load_manifest

    p = dict(
        formulation="PH101_e22",
        n_particles={"PH101": 600},
        die_radius=0.35e-3,
        seed=4,
        voxel_box_shrink_d50=0.5,
        curve_voxel_resolution=0,
        checkpoint_every_s=0.5,
    )
    whole = run_script("compact.py", dict(p, out=str(tmp_path / "whole")), tmp_path / "whole.job")
    assert whole.returncode == 0, whole.stdout_path.read_text()[-2000:]
    ref = load_manifest(tmp_path / "whole", required=True)
    assert not (tmp_path / "whole" / "checkpoint").exists()  # removed once the run has finished

    out = tmp_path / "cut"
    job = tmp_path / "cut.job"
    job.mkdir()
    table = write_table(job / "params.table", dict(p, out=str(out)))
    proc = subprocess.Popen(
        yade_command("compact.py"),
        cwd=job,
        env={**os.environ, "YADE_BATCH": f"{table}:2"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    # killed once a checkpoint of a bed that carries load exists: a resume while the fill is still loose (the
    # approach, or the first steps of the load) gives an equally valid but measurably different tablet, because the
    # not bit-identical restored scene diverges most in a granular gas (measured: 20.05 % from the approach, 20.41 %
    # from step 1,100 at 0 MPa; from steps 1,600-3,900 at 4-65 MPa 19.78-19.82 %, against 19.82 %; docs/run_format.md).
    # The 10 % of the target was chosen after the 1,100-step case failed in CI.
    from compaction.config import validate

    target = validate(dict(p, out=str(out))).pressure
    deadline = clock.time() + 300
    while clock.time() < deadline and _checkpoint_pressure(out) < 0.1 * target:
        clock.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "manifest.json").exists(), "the run finished before it was killed; make it longer"
    assert latest_checkpoint(out) is not None

    refused = run_script("compact.py", dict(p, out=str(out), resume=1, seed=5), tmp_path / "bad.job")
    assert refused.returncode == 2 and "seed = 5 (the run has 4)" in refused.stdout_path.read_text()
    res = run_script("compact.py", dict(p, out=str(out), resume=1), tmp_path / "resume.job")
    assert res.returncode == 0, res.stdout_path.read_text()[-2000:]
    assert "resumed from" in _log(out)
    man = load_manifest(out, required=True)
    assert man["results"]["resumed"] is True
    a, b = ref["results"], man["results"]
    # the same tablet (a resumed step sequence repeats at most one step's bookkeeping)
    assert abs(man["dem_steps"] - ref["dem_steps"]) <= 0.02 * ref["dem_steps"]
    assert b["porosity_in_cylinder_final"] == pytest.approx(a["porosity_in_cylinder_final"], abs=2e-3)
    assert b["peak_pressure_reported_Pa"] == pytest.approx(a["peak_pressure_reported_Pa"], rel=0.02)
    rows = pd.read_csv(out / "compaction.csv")
    assert rows["iteration"].is_monotonic_increasing and set(rows["phase"]) >= {"approach", "load", "unload"}


def _checkpoint_pressure(run):
    """Peak pressure [Pa] the newest good compaction checkpoint of ``run`` had seen (0: no checkpoint yet)."""
    from runfolder.checkpoint import latest_checkpoint, read_checkpoint

    try:  # the writer may be rotating the folders just now
        path = latest_checkpoint(run)
        return 0.0 if path is None else float(read_checkpoint(path)[1]["state"]["p_peak"])
    except (OSError, ValueError, KeyError):
        return 0.0


def _log(run):
    try:
        return (run / "log.txt").read_text()
    except OSError:
        return ""
