"""Parameter library: contents, immutability and validation errors."""

import dataclasses
import re
import shutil

import pytest

import params
from params import ParameterError


def test_all_eight_materials_in_si_with_sources():
    mats = params.load_materials()
    assert sorted(mats) == sorted(["PH101", "PH102", "MCC500", "MCC700", "MCC1000", "CCS", "SSG", "L-HPC"])
    ph = params.load_material("PH101")
    assert ph.d50 == pytest.approx(78e-6) and ph.true_density == pytest.approx(1561.0)
    assert ph.diffusivity == pytest.approx(396.39e-12) and ph.q_max == 1.45
    assert ph.d10 == pytest.approx(45e-6) and ph.d90 == pytest.approx(135e-6)
    assert ph.friction_angle == pytest.approx(0.41)
    assert ph.sd["true_density"] == pytest.approx(3.0)
    for m in mats.values():
        for key in ("d50", "s50", "true_density", "q_max", "diffusivity", "delta_r_max", "rmse"):
            assert re.search(r"Table|Appendix|Eq\.", m.sources[key]), (m.name, key)
    assert params.water_density() == 1000.0


def test_records_are_immutable():
    ph = params.load_material("PH101")
    with pytest.raises(dataclasses.FrozenInstanceError):
        ph.d50 = 1.0
    with pytest.raises(TypeError):
        ph.sources["d50"] = "x"
    dem = params.load_dem()
    with pytest.raises(TypeError):
        dem.luding.values["k1"] = 1.0


def test_dem_liquid_formulation_tables():
    dem = params.load_dem()
    assert (dem.luding.k1, dem.luding.kp) == (1e4, 1.4e5)
    assert dem.luding.kc_over_k1 == 0.1 and dem.luding.ks_over_k1 == 0.1 and dem.luding.phi_f == 0.999
    assert dem.timestep.compaction == 1e-8 and dem.timestep.swelling_update_steps == 100000
    assert dem.die.radius == pytest.approx(1e-3) and dem.die.height == pytest.approx(6e-3)
    assert dem.psd["PH101"].r_rel_fuzz == 0.18 and dem.psd["CCS"].r_rel_fuzz == 0.15
    lp = params.load_liquid()
    assert lp.water.viscosity == pytest.approx(1.002e-3) and lp.water.contact_angle == pytest.approx(
        64.3 * 3.141592653589793 / 180
    )
    assert lp.z_calibrated["PH101_e15"].z == 0.00993
    forms = params.load_formulations()
    assert sorted(forms) == sorted(["PH101_e10", "PH101_e15", "PH101_e22", "PH101_CCS2", "PH101_CCS5", "PH101_CCS8"])
    f = forms["PH101_CCS8"]
    assert f.components["PH101"] == pytest.approx(0.92) and f.c_ccs == pytest.approx(0.08)
    assert f.pressure == pytest.approx(158e6) and f.dem_particles == {"PH101": 9335, "CCS": 2828}
    assert f.experimental_porosity == pytest.approx(0.155) and f.experimental_porosity_sd == pytest.approx(0.005)
    # every formulation has a power law and a calibrated z
    assert set(forms) == set(lp.power_law) == set(lp.z_calibrated)
    doe = params.load_doe("thesis")
    assert doe.porosity == pytest.approx((0.10, 0.15, 0.22)) and doe.c_ccs == pytest.approx((0.0, 0.02, 0.05, 0.08))
    tabs = params.load_tablets()
    assert tabs["experimental"].diameter == pytest.approx(10e-3) and tabs["simulated"].diameter == pytest.approx(2e-3)


def test_unknown_names_are_clear_errors():
    with pytest.raises(ParameterError, match="unknown material 'MCC9'"):
        params.load_material("MCC9")
    with pytest.raises(ParameterError, match="unknown formulation"):
        params.load_formulation("nope")


def _copy(tmp_path, name):
    dst = tmp_path / name
    shutil.copy(params.HERE / name, dst)
    return dst


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    "old, new, message",
    [
        (
            'd50 = { value = 78, sd = 1, unit = "um", source = "Table 4.1 / Table 5.1" }',
            'd50 = { value = -78, unit = "um", source = "Table 4.1" }',
            r"material\.PH101\.d50\.value = -78: out of range.*allowed: number in \(0, inf\)",
        ),
        (
            'diffusivity = { value = 396.39, unit = "um^2/s", source = "Table 4.2" }',
            'diffusivity = { value = 0, unit = "um^2/s", source = "Table 4.2" }',
            r"material\.PH101\.diffusivity\.value = 0: out of range",
        ),
        (
            'true_density = { value = 1.561, sd = 0.003, unit = "g/cm^3", source = "Table 4.1 / Table 5.1" }',
            'true_density = { value = 1.561, unit = "kg/l", source = "Table 4.1" }',
            r"true_density\.unit = 'kg/l': unit not valid for a density; allowed: one of",
        ),
        (
            'q_max = { value = 1.45, sd = 0.31, unit = "1", source = "Table 4.1 (measured)" }',
            'q_max = { value = "1.45", unit = "1", source = "Table 4.1" }',
            r"q_max\.value = '1\.45': expected a number",
        ),
        (
            'q_max = { value = 1.45, sd = 0.31, unit = "1", source = "Table 4.1 (measured)" }',
            'q_max = { value = 1.45, unit = "1", source = "" }',
            r"q_max\.source = '': every value needs its source",
        ),
        (
            'rmse = { value = 0.35, unit = "um", source = "Table 4.2" }\n',
            (
                'rmse = { value = 0.35, unit = "um", source = "Table 4.2" }\n'
                'colour = { value = 1, unit = "1", source = "x" }\n'
            ),
            r"material\.PH101\.colour = .*unknown key",
        ),
        (
            'delta_r_max = { value = 5.3, unit = "um", source = "Table 4.2" }\n',
            "",
            r"material\.PH101\.delta_r_max = None: missing required key",
        ),
        (
            'd10 = { value = 45, sd = 1, unit = "um", source = "Table 5.2" }',
            'd10 = { value = 95, unit = "um", source = "Table 5.2" }',
            r"d10 = '9\.5e-05 m': d10 must be smaller than d50; allowed: < d50 = 7\.8e-05 m",
        ),
    ],
)
def test_material_errors_name_file_key_value_and_range(tmp_path, old, new, message):
    path = _edit(_copy(tmp_path, "materials.toml"), old, new)
    with pytest.raises(ParameterError, match=message) as exc:
        params.load_materials(path)
    assert str(path) in str(exc.value)


def test_dem_errors(tmp_path):
    path = _edit(_copy(tmp_path, "dem.toml"), "k1 = { value = 10000,", "k1 = { value = 200000,")
    with pytest.raises(
        ParameterError, match=r"luding\.k1 = '200000 N/m': the Luding law needs k1 < kp.*allowed: \(0, 140000\) N/m"
    ):
        params.load_dem(path)
    path = _edit(_copy(tmp_path, "dem.toml"), "phi_f = { value = 0.999,", "phi_f = { value = 1.5,")
    with pytest.raises(ParameterError, match=r"luding\.phi_f\.value = 1\.5: out of range.*\(0, 1\]"):
        params.load_dem(path)
    path = _edit(_copy(tmp_path, "dem.toml"), "kp = { value = 140000,", "kp = { value = -1,")
    with pytest.raises(ParameterError, match=r"luding\.kp\.value = -1"):
        params.load_dem(path)
    path = _edit(
        _copy(tmp_path, "dem.toml"),
        "swelling_update_steps = { value = 100000,",
        "swelling_update_steps = { value = 1.5,",
    )
    with pytest.raises(ParameterError, match=r"swelling_update_steps\.value = 1\.5: out of range.*integer"):
        params.load_dem(path)
    path = _edit(_copy(tmp_path, "dem.toml"), "[die]", "[dye]")
    with pytest.raises(ParameterError, match=r"dye = .*unknown table or key"):
        params.load_dem(path)


def test_formulation_errors(tmp_path):
    path = _edit(
        _copy(tmp_path, "formulations.toml"),
        'PH101 = { value = 95, unit = "%", source = "Table 5.3" }',
        'PH101 = { value = 90, unit = "%", source = "Table 5.3" }',
    )
    with pytest.raises(
        ParameterError, match=r"PH101_CCS5\.components = .*mass fractions sum to 0\.95; allowed: a sum of 1"
    ):
        params.load_formulations(path)
    path = _edit(
        _copy(tmp_path, "formulations.toml"),
        'porosity = { value = 22, unit = "%"',
        'porosity = { value = 122, unit = "%"',
    )
    with pytest.raises(ParameterError, match=r"formulation\.PH101_e22\.porosity\.value = 122: out of range.*\(0, 1\)"):
        params.load_formulations(path)
    path = _edit(
        _copy(tmp_path, "formulations.toml"),
        "components = { PH101 = { value = 100,",
        "components = { PH999 = { value = 100,",
    )
    with pytest.raises(ParameterError, match=r"components\.PH999 = .*unknown material"):
        params.load_formulations(path)


def test_liquid_errors(tmp_path):
    path = _edit(
        _copy(tmp_path, "liquid.toml"),
        'contact_angle = { value = 64.3, unit = "deg"',
        'contact_angle = { value = 95, unit = "deg"',
    )
    with pytest.raises(ParameterError, match=r"water\.contact_angle\.value = 95: out of range"):
        params.load_liquid(path)


def test_malformed_and_missing_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[material.X\nd50 = 1")
    with pytest.raises(ParameterError, match=r"bad\.toml: not valid TOML"):
        params.load_materials(bad)
    with pytest.raises(ParameterError, match="file not found"):
        params.load_materials(tmp_path / "missing.toml")
    bare = tmp_path / "bare.toml"
    bare.write_text('[material.X]\ndescription = "x"\nd50 = 5\n')
    with pytest.raises(ParameterError, match=r"material\.X\.d50 = 5: expected an inline table"):
        params.load_materials(bare)


def test_a_user_materials_file_without_water_loads(tmp_path):
    text = (params.HERE / "materials.toml").read_text()
    user = tmp_path / "user.toml"
    ccs_block = text[text.index("[material.CCS]") : text.index("[material.SSG]")].replace(
        "[material.CCS]", "[material.CCS_batch7]"
    )
    user.write_text(ccs_block)
    mats = params.load_materials(user)
    assert list(mats) == ["CCS_batch7"] and mats["CCS_batch7"].q_max == 3.16


CALIBRATED = """
[luding_calibrated.PH101]
k1 = { value = 1.5e4, unit = "N/m", source = "test calibration" }
kp = { value = 2.1e5, unit = "N/m", source = "test calibration" }
kc_over_k1 = { value = 0.1, unit = "1", source = "thesis" }
ks_over_k1 = { value = 0.1, unit = "1", source = "thesis" }
phi_f = { value = 0.4, unit = "1", source = "test calibration" }
g0 = { value = 0.0, unit = "N s/m", source = "thesis" }
"""


def _without_calibrated(text):
    return text.split("[luding_calibrated.")[0]


def test_named_luding_sets(tmp_path):
    """dem_params: 'thesis' is the one [luding] set; 'calibrated' a [luding_calibrated.<material>] table each."""
    dem = params.load_dem()
    assert params.luding_parameters("thesis", "CCS") is dem.luding
    with pytest.raises(
        ParameterError,
        match=r"dem_params = 'fitted': unknown Luding parameter set; allowed: one of \['thesis', 'calibrated'\]",
    ):
        params.luding_parameters("fitted", "PH101")
    path = tmp_path / "dem.toml"
    path.write_text(_without_calibrated((params.HERE / "dem.toml").read_text()) + CALIBRATED)
    cal = params.luding_parameters("calibrated", "PH101", path)
    assert (cal.k1, cal.kp, cal.phi_f) == (1.5e4, 2.1e5, 0.4) and cal.sources["k1"] == "test calibration"
    with pytest.raises(
        ParameterError,
        match=(
            r"luding_calibrated\.CCS = None: no calibrated Luding parameters for this material; "
            r"allowed: a material of \['PH101'\]"
        ),
    ):
        params.luding_parameters("calibrated", "CCS", path)
    path = tmp_path / "dem_bad_kp.toml"  # a new name: loaded files are cached by path
    path.write_text(
        _without_calibrated((params.HERE / "dem.toml").read_text()) + CALIBRATED.replace("value = 2.1e5", "value = 1e4")
    )
    with pytest.raises(
        ParameterError, match=r"luding_calibrated\.PH101\.k1 = '15000 N/m': the Luding law needs k1 < kp"
    ):
        params.load_dem(path)
    path = tmp_path / "dem_bad_phi.toml"
    path.write_text(
        _without_calibrated((params.HERE / "dem.toml").read_text())
        + CALIBRATED.replace("phi_f = { value = 0.4", "phi_f = { value = 0")
    )
    with pytest.raises(ParameterError, match=r"luding_calibrated\.PH101\.phi_f\.value = 0: out of range"):
        params.load_dem(path)
