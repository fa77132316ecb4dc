"""A formulation file of the user's (params.use_formulation_file): validation, defaults with warnings, overlay."""

from pathlib import Path

import pytest

import params
from params import ParameterError
from swelling.fitting import Quantity, material_toml

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


@pytest.fixture(autouse=True)
def no_overlay():
    params.clear_formulation_file()
    yield
    params.clear_formulation_file()


def write(tmp_path, text, name="mine.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


HEAD = """[formulation]
components = {{ {comps} }}
pressure = {{ value = 150, unit = "MPa", source = "test" }}
porosity = {{ value = 15, unit = "%", source = "test" }}
"""


def test_the_example_files_load_with_what_they_do_not_give_named_in_warnings():
    ff = params.load_formulation_file(EXAMPLES / "PH101_SSG5.toml")
    assert ff.formulation.name == "PH101_SSG5" and dict(ff.formulation.components) == {"PH101": 0.95, "SSG": 0.05}
    assert ff.formulation.pressure == pytest.approx(162e6) and ff.formulation.porosity == pytest.approx(0.15)
    text = " | ".join(ff.warnings)
    assert "SSG: no friction angle measured; PH101's 0.41 rad (Table 5.5) used" in text
    assert "DEM parameters of SSG not calibrated" in text and "no DEM size spread" in text
    assert ff.z["PH101_SSG5"].z == pytest.approx(0.00491)
    dcp = params.load_formulation_file(EXAMPLES / "PH101_DCP_CCS5.toml")
    filler = dcp.materials["DCP"]
    assert filler.q_max == 1.0 and filler.true_density == pytest.approx(2310.0) and filler.d50 == pytest.approx(1e-4)
    assert not any(w.startswith("CCS") or "of CCS" in w for w in dcp.warnings)  # the thesis's DEM covers CCS


def test_an_active_file_is_seen_by_every_library_lookup_and_leaves_the_library_alone(tmp_path):
    params.use_formulation_file(EXAMPLES / "PH101_SSG5.toml")
    assert params.load_formulation("PH101_SSG5").main_material == "PH101"
    assert params.load_materials()["SSG"].friction_angle == pytest.approx(0.41)
    assert params.load_dem().psd["SSG"].dem_d50 == pytest.approx(54e-6)
    assert params.load_liquid().z_calibrated["PH101_SSG5"].z == pytest.approx(0.00491)
    assert "PH101_CCS5" in params.load_formulations()  # the library's stay
    params.clear_formulation_file()
    assert "PH101_SSG5" not in params.load_formulations() and params.load_materials()["SSG"].friction_angle is None


def test_a_materials_own_luding_parameters_replace_the_sets_for_that_material_only(tmp_path):
    from compaction import config as compaction_config

    text = HEAD.format(comps="PH101 = 95, SSG = 5") + (
        '[dem.SSG]\nk1 = { value = 5000, unit = "N/m", source = "my nanoindentation" }\n'
        'kp = { value = 60000, unit = "N/m", source = "my nanoindentation" }\n'
    )
    f = write(tmp_path, text)
    ff = params.load_formulation_file(f)
    text_w = " | ".join(ff.warnings)
    assert "DEM parameters of SSG: k1, kp from the file; kc_over_k1, phi_f PH101's (Table 5.5)" in text_w
    assert "DEM parameters of SSG not calibrated" not in text_w
    params.use_formulation_file(f)
    ssg, ph101 = params.luding_parameters("thesis", "SSG"), params.luding_parameters("thesis", "PH101")
    assert (ssg.k1, ssg.kp) == (5000.0, 60000.0) and ssg.sources["k1"] == "my nanoindentation"
    assert ssg.phi_f == ph101.phi_f and (ph101.k1, ph101.kp) == (1e4, 1.4e5)  # the rest, and PH101, the set's
    cfg = compaction_config.validate({"formulation": ff.formulation.name, "scale": 0.1})
    assert cfg.luding["SSG"]["k1"] == 5000.0 and cfg.luding["SSG"]["kc"] == pytest.approx(0.1 * 5000.0)
    assert cfg.luding["PH101"]["k1"] == 1e4
    params.clear_formulation_file()
    assert params.luding_parameters("thesis", "SSG").k1 == 1e4  # the library is left alone
    bad = write(
        tmp_path,
        HEAD.format(comps="PH101 = 95, SSG = 5") + '[dem.SSG]\nk1 = { value = -1, unit = "N/m" }\n',
        "bad.toml",
    )
    with pytest.raises(ParameterError, match="dem.SSG.k1"):
        params.load_formulation_file(bad)
    params.use_formulation_file(write(tmp_path, text.replace("60000", "4000"), "inverted.toml"))
    with pytest.raises(ParameterError, match="k1 < kp"):
        compaction_config.validate({"formulation": "inverted", "scale": 0.1})


def test_a_changed_file_is_refused_where_a_run_expects_the_one_it_used(tmp_path):
    p = write(tmp_path, HEAD.format(comps="PH101 = 95, CCS = 5"))
    used = dict(params.load_formulation_file(p).files)
    p.write_text(p.read_text().replace("150", "140"))
    with pytest.raises(ParameterError, match="changed since the run that used it"):
        params.use_formulation_file(p, expect=used)


def test_a_characterised_material_comes_from_the_file_swelling_characterise_wrote(tmp_path):
    q = {
        "d50": Quantity(70.0, "um", "fit"),
        "s50": Quantity(0.8, "1", "fit"),
        "true_density": Quantity(1.5, "g/cm^3", "pycnometry"),
        "q_max": Quantity(2.0, "1", "fit"),
        "diffusivity": Quantity(300.0, "um^2/s", "fit"),
        "delta_r_max": Quantity(8.0, "um", "fit"),
        "rmse": Quantity(0.3, "um", "fit"),
    }
    (tmp_path / "fit").mkdir()
    (tmp_path / "fit" / "material.toml").write_text(material_toml("MCCX_fit", "fitted", q))
    p = write(tmp_path, HEAD.format(comps="MCCX = 100") + '\n[material.MCCX]\nfile = "fit/material.toml"\n')
    ff = params.load_formulation_file(p)
    assert ff.materials["MCCX"].diffusivity == pytest.approx(300e-12) and ff.formulation.name == "mine"
    assert str((tmp_path / "fit" / "material.toml").resolve()) in ff.files


@pytest.mark.parametrize(
    "text, match",
    [
        (HEAD.format(comps="PH101 = 95, XYZ = 5"), r"formulation.components.XYZ = 5.0: unknown material"),
        (HEAD.format(comps="PH101 = 90, CCS = 5"), r"formulation.components = .*sums to 95 %; allowed: 100 %"),
        (HEAD.format(comps="PH101 = 95, CCS = -5"), r"formulation.components.CCS = -5: mass fraction out of range"),
        (
            HEAD.format(comps="PH101 = 80, DCP = 20")
            + '[material.DCP]\nswelling = false\nd50 = { value = 100, unit = "um", source = "x" }\n',
            r"material.DCP.true_density = None: missing required key",
        ),
        (
            HEAD.format(comps="PH101 = 80, PH102 = 20") + "[material.PH102]\nswelling = false\n",
            r"material.PH102 = '...': a library material's name",
        ),
        (
            HEAD.format(comps="PH101 = 100").replace("[formulation]", '[formulation]\nname = "PH101_e15"'),
            r"formulation.name = 'PH101_e15': the name of a library formulation",
        ),
        (
            HEAD.format(comps="PH101 = 100") + '[material.X]\nfile = "nowhere.toml"\n',
            r"material.X.file = 'nowhere.toml': no such file",
        ),
        (
            HEAD.format(comps="PH101 = 100")
            + '[liquid]\nz = { value = 0.01, unit = "1", source = "x" }\nz_file = "a"\n',
            r"liquid.z = .*given twice",
        ),
        (HEAD.format(comps="PH101 = 100") + "[dem.CCS]\n", r"dem.CCS = '...': not a component"),
        (HEAD.format(comps="PH101 = 100") + "[tablet]\n", r"unknown"),
        (HEAD.format(comps="PH101 = 100").replace("pressure", "pessure"), r"formulation.pessure"),
    ],
)
def test_a_bad_file_is_one_error_naming_file_key_value_and_what_is_allowed(tmp_path, text, match):
    p = write(tmp_path, text)
    with pytest.raises(ParameterError, match=match) as exc:
        params.load_formulation_file(p)
    assert str(p) in str(exc.value) and "allowed" in str(exc.value)


def test_the_z_regressions_refuse_a_disintegrant_they_do_not_cover():
    from disintegration.config import z_for

    params.use_formulation_file(EXAMPLES / "PH101_SSG5.toml")
    with pytest.raises(ParameterError, match="no z regression for PH101_SSG5.*not SSG"):
        z_for("PH101_SSG5", "regression", 0.15)
    assert z_for("PH101_SSG5", "calibrated", 0.15) == pytest.approx(0.00491)  # the file's own z
    assert z_for("PH101_CCS5", "regression", 0.15) > 0


def test_a_file_with_only_a_target_porosity_needs_the_search_or_a_pressure(tmp_path):
    from compaction import config

    p = write(
        tmp_path,
        HEAD.format(comps="PH101 = 100").replace('pressure = { value = 150, unit = "MPa", source = "test" }\n', ""),
    )
    ff = params.load_formulation_file(p)
    assert ff.formulation.porosity == pytest.approx(0.15) and not ff.formulation.pressure == ff.formulation.pressure
    with pytest.raises(ParameterError, match="pressure = None: no compaction pressure.*python -m tablet searches"):
        config.validate({"formulation_file": str(p)})
    params.clear_formulation_file()
    assert config.validate({"formulation_file": str(p), "pressure": 150e6}).pressure == 150e6
