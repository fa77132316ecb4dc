"""User formulation files outside the repository, end to end on tiny tablets: compaction, disintegration, report."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.report import build_report
from launch.process import run_script
from runfolder.manifest import load_manifest
from testdata.tiny_compact import THESIS_TINY

pytestmark = pytest.mark.yade

Z = 'z = { value = 0.005, unit = "1", source = "assumed for the test" }'
FILES = {
    "PH101_SSG": ("PH101 = 95, SSG = 5", "", {"PH101": 140, "SSG": 20}),
    "PH102_LHPC": ("PH102 = 95, L-HPC = 5", "", {"PH102": 60, "L-HPC": 12}),
    "PH101_DCP_CCS": (
        "PH101 = 70, DCP = 25, CCS = 5",
        '[material.DCP]\nswelling = false\ntrue_density = { value = 2.31, unit = "g/cm^3", source = "test" }\n'
        'd50 = { value = 90, unit = "um", source = "test" }\n',
        {"PH101": 120, "DCP": 25, "CCS": 20},
    ),
}


@pytest.mark.parametrize("name", list(FILES))
def test_a_users_file_compacts_swells_and_reports_with_its_warnings(tmp_path, name):
    comps, extra, counts = FILES[name]
    ff = tmp_path / "mine" / f"{name}.toml"
    ff.parent.mkdir()
    ff.write_text(
        f"[formulation]\ncomponents = {{ {comps} }}\n"
        'pressure = { value = 150, unit = "MPa", source = "test" }\n'
        'porosity = { value = 18, unit = "%", source = "test" }\n' + extra + f"\n[liquid]\n{Z}\n"
    )
    comp = tmp_path / "compact"
    res = run_script(
        "compact.py",
        dict(
            formulation_file=str(ff),
            n_particles=counts,
            die_radius=0.25e-3,
            voxel_box_shrink_d50=0.5,
            curve_voxel_resolution=0,
            out=str(comp),
            seed=2,
        ),
        tmp_path,
    )
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    man = load_manifest(comp, required=True)
    assert man["parameters"]["formulation"] == name and man["formulation_file"]["path"] == str(ff)
    assert (comp / "formulation.toml").read_text() == ff.read_text()
    assert "WARNING: DEM parameters of" in (comp / "log.txt").read_text()
    dis = tmp_path / "swell"
    res = run_script(
        "disintegrate.py",
        dict(state=str(comp), out=str(dis), liquid_mode="model", stop="end_time", end_time=0.3, voxel_resolution=50),
        tmp_path,
    )
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    dman = load_manifest(dis, required=True)
    assert dman["parameters"]["z"] == pytest.approx(0.005)  # the file's z (no regression covers these blends)
    assert dman["formulation_file"]["warnings"] == man["formulation_file"]["warnings"]
    ts = pd.read_csv(dis / "timeseries.csv")
    assert ts["front_depth_m"].iloc[-1] > 0 and ts["wetted_fraction"].iloc[-1] > 0
    assert set(dman["results"]["particles"]) == set(counts)
    html = build_report([dis]).read_text()
    assert "WARNING (formulation file)" in html and name in html


def test_a_changed_formulation_file_stops_the_disintegration_of_its_compact(tmp_path):
    ff = tmp_path / "f.toml"
    ff.write_text(
        "[formulation]\ncomponents = { PH101 = 100 }\n"
        'pressure = { value = 150, unit = "MPa", source = "t" }\nporosity = { value = 18, unit = "%", source = "t" }\n'
    )
    comp = tmp_path / "compact"
    res = run_script(
        "compact.py",
        dict(
            formulation_file=str(ff),
            n_particles={"PH101": 120},
            die_radius=0.25e-3,
            voxel_box_shrink_d50=0.5,
            curve_voxel_resolution=0,
            out=str(comp),
        ),
        tmp_path,
    )
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    ff.write_text(ff.read_text().replace("150", "120"))
    res = run_script("disintegrate.py", dict(state=str(comp), out=str(tmp_path / "d"), end_time=0.1), tmp_path)
    assert res.returncode == 2
    assert "changed since the run that used it" in res.stdout_path.read_text()
    assert json.loads((comp / "manifest.json").read_text())["formulation_file"]["sha256"]


REFERENCE = Path(__file__).resolve().parent / "data" / "thesis_tiny_disintegration_466f9e7.csv"
"""A thesis formulation's tiny compaction and model-front disintegration by commit 466f9e7, the last before
formulation files (issue 21): the library path must give the same numbers since."""


def test_a_thesis_formulation_gives_the_results_it_gave_before_formulation_files(tmp_path):
    comp = dict(THESIS_TINY, out=str(tmp_path / "compact"))
    res = run_script("compact.py", comp, tmp_path / "cjob")
    assert res.returncode == 0, res.stdout_path.read_text()[-2000:]
    dis = {
        "state": str(tmp_path / "compact"),
        "out": str(tmp_path / "dis"),
        "liquid_mode": "model",
        "stop": "end_time",
        "end_time": 0.3,
        "voxel_resolution": 50,
        "vtk": False,
    }
    res = run_script("disintegrate.py", dis, tmp_path / "djob")
    assert res.returncode == 0, res.stdout_path.read_text()[-2000:]
    ref, new = pd.read_csv(REFERENCE), pd.read_csv(tmp_path / "dis" / "timeseries.csv")
    assert len(new) == len(ref) == 17
    compared = [c for c in ref.columns if c != "wall_s"]
    assert {"front_depth_m", "swelling_m", "thickness_swelling_m", "r_c_m", "dem_steps"} <= set(compared)
    for c in compared:  # one thread, the same YADE build: bit for bit
        assert np.array_equal(new[c].to_numpy(), ref[c].to_numpy(), equal_nan=True), c
