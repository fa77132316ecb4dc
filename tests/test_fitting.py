"""Fits of thesis Eq. 4.4 to radius curves and the material entry (swelling.fitting)."""

import math
import tomllib

import numpy as np
import pytest

from swelling import fitting
from swelling.fitting import FitError, Quantity
from swelling.model import max_radius, radius

D_CCS, Q_CCS, RHO_CCS = 739.75e-12, 3.16, 1403.0  # thesis Tables 4.1-4.2 (SI)
T = np.arange(40) * 1.25  # [s]; spans the approach to the plateau of r0 = 150 um


def noisy_curve(r0=150e-6, D=D_CCS, q=Q_CCS, rho=RHO_CCS, noise=0.3e-6, seed=0, t=T):
    r = radius(t, r0, D, q, rho)
    r = r + np.random.default_rng(seed).normal(0.0, noise, t.size)
    r[0] = r0  # r0 is by definition the first-frame radius
    return t, r


def test_fit_d_and_q_max_recovers_truth():
    t, r = noisy_curve()
    fit = fitting.fit_swelling(t, r, RHO_CCS)
    assert fit.fitted == ("D", "q_max")
    assert fit.D == pytest.approx(D_CCS, rel=0.01)
    assert fit.q_max == pytest.approx(Q_CCS, rel=0.01)
    assert fit.D_ci95[0] < D_CCS < fit.D_ci95[1]
    assert fit.q_max_ci95[0] < Q_CCS < fit.q_max_ci95[1]
    assert fit.rmse == pytest.approx(0.3e-6, rel=0.3)  # RMSE [m] ~ the noise
    assert fit.n_points == t.size - 1 and fit.dof == t.size - 3
    assert fit.r0 == (150e-6,)
    assert fit.delta_r_max[0] == pytest.approx(float(max_radius(150e-6, fit.q_max, RHO_CCS)) - 150e-6)
    np.testing.assert_allclose(fit.delta_r(t), radius(t, 150e-6, fit.D, fit.q_max, RHO_CCS) - 150e-6)


def test_fit_d_only_recovers_d():
    t, r = noisy_curve(r0=60e-6, t=np.arange(30) * 0.4, seed=3)
    fit = fitting.fit_swelling(t, r, RHO_CCS, q_max=Q_CCS)
    assert fit.fitted == ("D",) and fit.q_max == Q_CCS and fit.q_max_ci95 is None and fit.q_max_se is None
    assert fit.D == pytest.approx(D_CCS, rel=0.01)
    assert fit.D_ci95[0] < D_CCS < fit.D_ci95[1]


def test_confidence_intervals_have_nominal_coverage():
    hits_d = hits_q = 0
    n = 40
    for seed in range(n):
        fit = fitting.fit_swelling(*noisy_curve(noise=1.0e-6, seed=100 + seed, t=T[::2]), RHO_CCS)
        hits_d += fit.D_ci95[0] < D_CCS < fit.D_ci95[1]
        hits_q += fit.q_max_ci95[0] < Q_CCS < fit.q_max_ci95[1]
    # 95 % intervals: binomial sd of the hit rate ~3.4 % at n = 40 (seeds fixed: deterministic)
    assert 0.85 <= hits_d / n <= 1.0
    assert 0.85 <= hits_q / n <= 1.0


def test_fit_along_the_axes():
    t = np.arange(40) * 1.5
    a0, b0 = 150e-6, 110e-6
    major = 2 * radius(t, a0, D_CCS, Q_CCS, RHO_CCS)
    minor = 2 * radius(t, b0, 2 * D_CCS, 2.0, RHO_CCS)  # anisotropic swelling
    fits = fitting.fit_axes(t, major, minor, RHO_CCS)
    assert fits["major"].D == pytest.approx(D_CCS, rel=1e-6) and fits["major"].q_max == pytest.approx(Q_CCS, rel=1e-6)
    assert fits["minor"].D == pytest.approx(2 * D_CCS, rel=1e-6) and fits["minor"].q_max == pytest.approx(2.0, rel=1e-6)
    assert fits["major"].r0 == (a0,) and fits["minor"].r0 == (b0,)


def test_joint_fit_and_replicates():
    curves = [noisy_curve(r0=r0, seed=k, noise=0.2e-6) for k, r0 in enumerate((130e-6, 150e-6, 170e-6))]
    joint = fitting.fit_swelling_joint(curves, RHO_CCS)
    assert joint.D == pytest.approx(D_CCS, rel=0.01) and joint.q_max == pytest.approx(Q_CCS, rel=0.01)
    assert joint.r0 == pytest.approx((130e-6, 150e-6, 170e-6))
    assert joint.n_points == 3 * (T.size - 1)
    singles = [fitting.fit_swelling(t, r, RHO_CCS) for t, r in curves]
    s = fitting.replicate_summary(singles)
    assert s.n == 3 and s.fitted == ("D", "q_max")
    assert s.D_mean == pytest.approx(np.mean([f.D for f in singles]))
    assert s.D_sd == pytest.approx(np.std([f.D for f in singles], ddof=1))
    assert s.q_max_sd == pytest.approx(np.std([f.q_max for f in singles], ddof=1))
    assert s.r0_mean == pytest.approx(150e-6)
    one = fitting.replicate_summary(singles[:1])
    assert one.n == 1 and one.D_sd is None
    d = s.to_dict()
    assert d["fitted"] == ["D", "q_max"] and d["D_mean"] == s.D_mean


def test_to_dict_is_json_ready():
    import json

    fit = fitting.fit_swelling(*noisy_curve(), RHO_CCS)
    d = json.loads(json.dumps(fit.to_dict(), allow_nan=False))
    assert d["D"] == fit.D and d["D_ci95"] == list(fit.D_ci95) and d["q_max_ci95"] == list(fit.q_max_ci95)
    assert d["r0"] == 150e-6 and d["delta_r_max"] == fit.delta_r_max[0] and d["rmse"] == fit.rmse


def test_fit_errors_are_clear():
    t, r = noisy_curve()
    with pytest.raises(FitError, match="insufficient data"):
        fitting.fit_swelling(t[:3], r[:3], RHO_CCS)  # 2 points after t = 0 for 2 parameters
    with pytest.raises(FitError, match="insufficient data"):
        fitting.fit_swelling_joint([(t, r), (t[:1], r[:1])], RHO_CCS)  # a curve of the dry frame only
    with pytest.raises(FitError, match="no swelling"):
        fitting.fit_swelling(t, np.full(t.size, 150e-6), RHO_CCS)
    with pytest.raises(FitError, match="did not converge"):
        fitting.fit_swelling(t, 150e-6 + 1e-6 * t, RHO_CCS)  # linear growth, no plateau: Q_max unbounded
    with pytest.raises(FitError, match="not identifiable"):
        fitting.fit_swelling(t, np.r_[150e-6, np.full(t.size - 1, 180e-6)], RHO_CCS)  # a step: D unresolved
    with pytest.raises(FitError, match="t = 0"):
        fitting.fit_swelling(t + 1.0, r, RHO_CCS)
    with pytest.raises(FitError, match="lengths"):
        fitting.fit_swelling(t, r[:-1], RHO_CCS)
    with pytest.raises(FitError, match="q_max must be > 1"):
        fitting.fit_swelling(t, r, RHO_CCS, q_max=0.5)
    with pytest.raises(FitError, match="non-finite"):
        fitting.fit_swelling(t, np.where(t > 5, np.nan, r), RHO_CCS)
    assert issubclass(FitError, ValueError)


# --------------------------------------------------------------------------- material entry


def entry_quantities():
    fits = [fitting.fit_swelling(*noisy_curve(seed=k, noise=0.2e-6), RHO_CCS) for k in range(3)]
    return fits, fitting.characterised_material(
        fits, inputs=["video1.mp4", "video2.mp4", "video3.mp4"], s50=0.66, rho_s_source="Table 4.1"
    )


def test_material_toml_round_trip():
    fits, q = entry_quantities()
    text = fitting.material_toml("CCS_fit", 'CCS "from" C:\\videos\nby test', q)
    data = tomllib.loads(text)
    entry = data["material"]["CCS_fit"]
    assert entry["description"] == 'CCS "from" C:\\videos\nby test'
    assert set(entry) == {"description", "d50", "s50", "true_density", "q_max", "diffusivity", "delta_r_max", "rmse"}
    for key, value in entry.items():
        if key == "description":
            continue
        assert isinstance(value["value"], float) and value["source"].strip()
        assert value["unit"] in fitting.ALLOWED_UNITS
        assert value.get("sd", 0.0) >= 0
    s = fitting.replicate_summary(fits)
    # the writer divides by 1e-12 m^2/s, this multiplies by 1e12: the two roundings may differ in the last bit
    assert entry["diffusivity"]["unit"] == "um^2/s" and entry["diffusivity"]["value"] == pytest.approx(
        s.D_mean * 1e12, rel=1e-14
    )
    assert entry["diffusivity"]["sd"] == pytest.approx(s.D_sd * 1e12)
    assert entry["q_max"]["value"] == pytest.approx(s.q_max_mean) and entry["q_max"]["unit"] == "1"
    assert entry["d50"]["value"] == pytest.approx(300.0) and "2 x mean" in entry["d50"]["source"]
    assert entry["true_density"] == {"value": 1403.0, "unit": "kg/m^3", "source": "Table 4.1"}
    assert entry["delta_r_max"]["value"] == pytest.approx(s.delta_r_max_mean * 1e6)
    assert entry["rmse"]["unit"] == "um" and entry["rmse"]["value"] == pytest.approx(s.rmse_mean * 1e6)
    # a name that is not a bare key is quoted
    assert tomllib.loads(fitting.material_toml("CCS fit.v2", "x", q))["material"]["CCS fit.v2"]["s50"]["value"] == 0.66


def test_fixed_q_max_and_known_d50_in_entry():
    fits = [fitting.fit_swelling(*noisy_curve(seed=1), RHO_CCS, q_max=Q_CCS)]
    q = fitting.characterised_material(
        fits, inputs=["v.mp4"], s50=1.003, rho_s_source="lib", q_max_source="Table 4.1 (measured)",
        d50=54e-6, d50_source="Table 4.1",
    )  # fmt: skip
    assert q["q_max"].value == Q_CCS and q["q_max"].source == "Table 4.1 (measured)" and q["q_max"].sd is None
    assert q["d50"].value == pytest.approx(54.0) and q["d50"].source == "Table 4.1"
    assert q["diffusivity"].sd == pytest.approx(fits[0].D_se * 1e12)  # one particle: standard error
    assert q["s50"].value == 1.0 and "clipped" in q["s50"].note


def test_quantity_validation():
    with pytest.raises(ValueError, match="unit"):
        Quantity(1.0, "furlong", "x")
    with pytest.raises(ValueError, match="source"):
        Quantity(1.0, "um", " ")
    with pytest.raises(ValueError, match="sd"):
        Quantity(1.0, "um", "x", sd=-1.0)
    with pytest.raises(ValueError, match="finite"):
        Quantity(math.nan, "um", "x")
    with pytest.raises(TypeError):
        fitting.material_toml("x", "y", {"d50": 1.0})


def test_material_toml_loads_in_parameter_library(tmp_path):
    import params

    _, q = entry_quantities()
    path = tmp_path / "fit_material.toml"
    path.write_text(fitting.material_toml("CCS_fit", "CCS characterised by a test", q))
    materials = params.load_materials(path)
    m = materials["CCS_fit"]
    assert m.diffusivity == pytest.approx(q["diffusivity"].value * 1e-12)
    assert m.true_density == pytest.approx(1403.0)
    assert m.q_max == pytest.approx(q["q_max"].value)
    assert m.d50 == pytest.approx(q["d50"].value * 1e-6)
    assert m.delta_r_max == pytest.approx(q["delta_r_max"].value * 1e-6)
