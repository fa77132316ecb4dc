"""YADE runs a Luding scene that imports the project's pure modules (the environment serves both sides)."""

import json
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.yade
def test_check_install_scene_from_another_directory(tmp_path):
    out = tmp_path / "result.json"
    proc = subprocess.run(
        ["yade", "-n", "-x", str(ROOT / "yade_scripts" / "check_install.py"), str(out)],
        cwd=tmp_path,  # not the project root: the script must find the modules itself
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    res = json.loads(out.read_text())
    assert res["yade_version"] == "2023.02a"
    assert int(res["numpy"].split(".")[0]) < 2
    assert res["spheres"] == 20 and res["all_finite"]
    assert res["material_density_kg_m3"] == 1561.0
    # swelling applied inside YADE: radius, mass x f^3, inertia x f^5
    f = res["growth_factor"]
    assert f > 1.0
    assert res["mass_ratio"] == pytest.approx(f**3, rel=1e-9)
    assert res["inertia_ratio"] == pytest.approx(f**5, rel=1e-9)
    # the grown sphere touches its neighbour: the collider found the contact made by growth alone
    assert res["contacts_of_swollen_sphere_after_growth"] >= 1
    assert res["front_at_1s_m"] == pytest.approx(0.2395e-3)
