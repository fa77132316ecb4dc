"""Break-up (issue 22): the wet-bond model (disintegration/bonds.py) and the removal of fragments in the
disintegration loop, against the fake engine; the YADE side is in tests/test_disintegration_yade.py."""

import math

import numpy as np
import pandas as pd
import pytest

from disintegration.bonds import (
    BondContacts,
    BondLedger,
    drag_force,
    holding_pairs,
    pair_keys,
    tensile_strength,
    wet_factor,
)
from disintegration.driver import EXIT_DONE, DisintegrationRun
from measures.fragments import first_time_below, mass_fractions
from params import ParameterError
from runfolder.manifest import load_manifest
from testdata.fake_engine import FakeEngine, fake_compact

# ----------------------------------------------------------------------------- the model, pure


def test_the_wet_factor_relaxes_from_one_to_the_wet_value_with_its_time_constant():
    start = np.array([np.nan, 0.0, 1.0, 3.0])  # dry, wetted at 0 s, 1 s, and later than now
    w = wet_factor(2.0, start, 0.2, 1.0)
    assert w[0] == 1.0 and w[3] == 1.0
    assert w[1] == pytest.approx(0.2 + 0.8 * math.exp(-2.0))
    assert w[2] == pytest.approx(0.2 + 0.8 * math.exp(-1.0))  # one time constant: 1/e of the way left
    assert np.all(wet_factor(2.0, start, 0.2, 0.0)[1:3] == 0.2)  # tau = 0: at once
    assert wet_factor(1e6, start, 0.0, 1.0)[1] == 0.0


def test_a_bond_is_as_wet_as_its_wetter_sphere_and_only_the_compactions_intact_contacts_are_bonds():
    ledger = BondLedger(5, [(0, 1), (2, 1), (3, 4)], [10.0, 20.0, 30.0])
    w = np.array([1.0, 0.5, 0.25, 1.0, 1.0])
    pairs = np.array([(1, 0), (1, 2), (3, 4), (0, 2)])  # either order; (0, 2) was never bonded
    kc_now = np.array([10.0, 4.0, 0.0, 0.0])  # (3, 4) broke and touched again: its new contact has no adhesion
    assert np.allclose(ledger.strength(pairs, kc_now, w), [5.0, 5.0, 0.0, 0.0])
    assert ledger.intact(pairs, kc_now) == (2, 3)
    again = BondLedger.from_state(ledger.state())
    assert np.array_equal(again.keys, ledger.keys) and np.array_equal(again.kc0, ledger.kc0)
    assert np.allclose(again.strength(pairs, kc_now, w), [5.0, 5.0, 0.0, 0.0])
    assert np.array_equal(pair_keys([(2, 1)], 5), pair_keys([(1, 2)], 5))
    empty = BondLedger(3, np.zeros((0, 2)), np.zeros(0))
    assert np.all(empty.strength([(0, 1)], [1.0], np.ones(3)) == 0.0)
    with pytest.raises(ValueError):
        BondLedger(3, [(0, 1)], [-1.0])


def _contacts(kc, fn, overlap=None, delta0=None):
    n = len(kc)
    return BondContacts(
        np.array([(k, k + 1) for k in range(n)]),
        np.asarray(kc, float),
        np.full(n, 100.0),  # k2 [N/m]
        np.full(n, 0.01) if delta0 is None else np.asarray(delta0, float),
        np.full(n, 0.02) if overlap is None else np.asarray(overlap, float),
        np.asarray(fn, float),
    )


def test_the_first_rule_holds_by_a_bond_with_adhesion_left_or_a_pressed_contact_not_by_touching():
    c = _contacts(kc=[0.0, 1.0, 0.0], fn=[0.0, 0.0, 0.0], overlap=[0.02, 0.005, 0.005])
    assert holding_pairs(c).tolist() == [[0, 1], [1, 2]]  # 3 only touches 2 (overlap below delta0): loose


def test_luding_tensile_strength_is_where_the_unloading_branch_meets_the_adhesive_one():
    kc, k2, d0 = 30.0, 100.0, 0.01
    f = tensile_strength(kc, k2, d0)
    delta = f / kc  # on the adhesive branch -kc delta ...
    assert k2 * (delta - d0) == pytest.approx(-f)  # ... and on the unloading branch k2 (delta - delta0)
    assert np.all(tensile_strength([0.0, 1.0], [100.0, 100.0], [0.01, 0.0]) == 0.0)  # no adhesion, no flattening


def test_the_force_rule_holds_by_a_bond_or_a_compressive_force_at_least_the_hold_force():
    # strengths kc k2 d0 / (k2 + kc) with k2 = 100 N/m, d0 = 0.01 m: 0.5 N for kc = 100, 0.0099 N for kc = 1
    c = _contacts(kc=[100.0, 1.0, 0.0, 0.0], fn=[0.0, 0.0, 0.2, 0.01])
    assert holding_pairs(c, hold_force=0.1).tolist() == [[0, 1], [2, 3]]
    assert holding_pairs(c, hold_force=0.005).tolist() == [[0, 1], [1, 2], [2, 3], [3, 4]]
    assert holding_pairs(c, hold_force=1.0).tolist() == []


def test_the_drag_is_stokes_law():
    assert drag_force(1e-3, 1e-4, 0.1) == pytest.approx(3 * math.pi * 1e-3 * 1e-4 * 0.1)


def test_fragment_masses_add_up_and_the_crossing_time_is_interpolated():
    f = mass_fractions([0, 0, 1, 2, 2, 2], [1.0, 1.0, 2.0, 1.0, 1.0, 4.0])
    assert np.allclose(f, [0.6, 0.2, 0.2]) and f.sum() == pytest.approx(1.0)
    assert first_time_below([0, 1, 2, 3], [1.0, 0.8, 0.0, 0.0], 0.4) == pytest.approx(1.5)
    assert math.isnan(first_time_below([0, 1], [1.0, 0.9], 0.1))
    assert first_time_below([0, 1], [0.05, 0.0], 0.1) == 0.0


# ----------------------------------------------------------------------------- the loop, fake engine


@pytest.fixture()
def compact(tmp_path):
    return fake_compact(tmp_path / "compact")


class SplittingEngine(FakeEngine):
    """The fake engine, whose top layer of spheres moves off sideways, as one piece, at its ``split_at_run``-th
    DEM call (a fragment breaking off the tablet)."""

    split_at_run = 6

    def run(self, steps):
        super().run(steps)
        if self.runs == self.split_at_run:
            p0 = self._ref[0]
            top = p0[:, 2] > p0[:, 2].max() - 1e-6
            p0[top, 0] += 3.0 * float(np.ptp(p0[:, 0]))
            self.pos[top] = p0[top]


def start(compact, out, engine_cls=FakeEngine, **raw):
    run = DisintegrationRun(
        dict(dict(state=str(compact), out=str(out), voxel_resolution=50, vtk=False, threads=1), **raw), "test"
    )
    scene = run.open()
    engine = engine_cls.load(scene.state_file)
    return engine, run.execute(engine)


def test_with_the_model_on_wetted_bonds_get_the_wet_factor_and_new_contacts_do_not_stick(compact, tmp_path):
    out = tmp_path / "run"
    # the force rule: the DEM itself uses the weakened adhesion (the static rule keeps the dry law, tested below)
    engine, code = start(
        compact,
        out,
        wet_bonds=1,
        hold_rule="force",
        wet_bond_factor=0.3,
        wet_bond_time=0.5,
        stop="end_time",
        end_time=2.0,
        vtk=True,
    )
    assert code == EXIT_DONE
    assert not engine.sticky  # no_new_adhesion was called
    vtp = sorted((out / "vtk").glob("particles_*.vtp"))
    assert vtp and 'Name="carried_away"' in vtp[-1].read_text()  # VTK of every snapshot, the new flag with it
    snap = np.load(out / pd.read_csv(out / "snapshots" / "index.csv")["file"].iloc[-1])
    w = wet_factor(float(snap["time_s"]), snap["swell_start_s"], 0.3, 0.5)
    pairs, kc, kc0 = snap["bond_pair"], snap["bond_kc_N_m"], snap["bond_kc0_N_m"]
    was = snap["bond_compaction_pair"]
    assert np.allclose(kc0[was], 100.0) and np.all(kc0[~was] == 0.0)  # the fake engine's kc0
    bonded = was & (kc > 0)  # the rest of the compaction pairs broke and touched again
    assert bonded.any()
    # the final snapshot is taken after the last relaxation: kc as set before it, at that update's time
    assert np.allclose(kc[bonded], 100.0 * np.minimum(w[pairs[bonded, 0]], w[pairs[bonded, 1]]), rtol=1e-12)
    assert np.all(kc[~was] == 0.0)
    man = load_manifest(out, required=True)
    assert man["parameters"]["detach"] == "fragments"  # implied by the model
    ts = pd.read_csv(out / "timeseries.csv")
    intact = ts["bonds_intact_fraction"].dropna().to_numpy()
    assert intact.size and np.all(np.diff(intact) <= 0)  # bonds break; none heals


def test_the_force_rule_breaks_a_bond_for_good_once_it_is_weaker_than_the_hold_force(compact, tmp_path):
    out = tmp_path / "run"
    # the fake's bonds: kc0 = 100 N/m, k2 = 1000 N/m, delta0 half the overlap; a strength between the two forces
    probe = FakeEngine.load(compact / "state.yade.gz").bonds()
    strength0 = tensile_strength(probe.kc, probe.k2, probe.delta0)
    hold = float(np.median(strength0)) / 4
    engine, code = start(
        compact,
        out,
        wet_bonds=1,
        hold_rule="force",
        wet_bond_factor=0.0,
        wet_bond_time=0.5,
        hold_force=hold,
        stop="end_time",
        end_time=2.0,
        snapshot_interval=0.5,
    )
    assert code == EXIT_DONE
    man = load_manifest(out, required=True)
    assert man["parameters"]["hold_rule"] == "force" and man["results"]["hold_force_N"] == hold
    assert "hold_force as given" in (out / "log.txt").read_text()
    snaps = pd.read_csv(out / "snapshots" / "index.csv")
    broken, n_broken = set(), []
    for f in snaps["file"]:
        snap = np.load(out / f)
        kc, s = snap["bond_kc_N_m"], snap["bond_tensile_strength_N"]
        # no contact keeps adhesion below the hold force: it was set to 0 (broken)
        assert np.all((kc == 0) | (s >= hold * (1 - 1e-12)))
        keys = pair_keys(snap["bond_pair"], len(snap["swell_start_s"]))
        now = set(keys[snap["bond_compaction_pair"] & (kc == 0)].tolist())
        # a broken bond stays broken: none of the earlier ones has adhesion again while its spheres touch
        assert not (broken & set(keys[kc > 0].tolist()))
        broken |= now
        n_broken.append(len(now))
    assert n_broken[0] == 0 and max(n_broken) > 0  # dry at t = 0; the weakening broke some


class TensionEngine(FakeEngine):
    """The fake engine whose top layer's contacts carry a tension (negative normal force) of ``pull`` [N]: the
    pull of a swelling neighbour, in the caricature."""

    pull = 0.0

    def bonds(self):
        c = super().bonds()
        p0 = self._ref[0]
        top = p0[:, 2] > p0[:, 2].max() - 1e-6
        fn = np.where(top[c.pairs[:, 0]] | top[c.pairs[:, 1]], -self.pull, c.fn)
        return c._replace(fn=fn)


def test_the_static_rule_keeps_the_dry_law_and_breaks_a_bond_once_its_tension_exceeds_its_wet_strength(
    compact, tmp_path
):
    probe = FakeEngine.load(compact / "state.yade.gz").bonds()
    strength0 = float(np.median(tensile_strength(probe.kc, probe.k2, probe.delta0)))
    TensionEngine.pull = 0.5 * strength0  # held while the bond keeps half its dry strength, broken after
    out = tmp_path / "run"
    engine, code = start(
        compact,
        out,
        TensionEngine,
        wet_bonds=1,
        wet_bond_factor=0.0,
        wet_bond_time=0.5,
        hold_rule="static",
        hold_force=1e-12,
        stop="end_time",
        end_time=2.0,
        snapshot_interval=0.5,
    )
    assert code == EXIT_DONE
    man = load_manifest(out, required=True)
    assert man["results"]["bonds_broken_by_static_tension"] > 0
    snaps = pd.read_csv(out / "snapshots" / "index.csv")
    for f in snaps["file"]:
        snap = np.load(out / f)
        kc, was = snap["bond_kc_N_m"], snap["bond_compaction_pair"]
        # an intact bond has its dry kc0 (the DEM keeps the dry law): the wet factor acts on the strength only
        assert np.all((kc[was] == 0.0) | (kc[was] == snap["bond_kc0_N_m"][was]))
    # an intact bond under the pull still had a wet strength (w kc0 in Luding's limit) of at least the pull
    checked = 0
    for f in snaps["file"]:
        snap = np.load(out / f)
        kc, kc0, p = snap["bond_kc_N_m"], snap["bond_kc0_N_m"], snap["bond_pair"]
        w = wet_factor(float(snap["time_s"]), snap["swell_start_s"], 0.0, 0.5)
        k2 = 1000.0  # the fake's k_n
        intact = snap["bond_compaction_pair"] & (kc > 0)
        delta0 = snap["bond_tensile_strength_N"][intact] * (k2 + kc0[intact]) / (kc0[intact] * k2)
        wet = tensile_strength(kc0[intact] * np.minimum(w[p[intact, 0]], w[p[intact, 1]]), k2, delta0)
        pulled = snap["bond_normal_force_N"][intact] < 0
        assert np.all(wet[pulled] >= TensionEngine.pull * (1 - 1e-9))
        checked += int(pulled.sum())
    assert checked > 0
    with pytest.raises(ParameterError, match="hold_rule = 'static'"):
        start(compact, tmp_path / "rt", wet_bonds=1, hold_rule="static", scheme="realtime")


def test_a_fragment_that_breaks_off_is_carried_away_and_the_masses_add_up(compact, tmp_path):
    out = tmp_path / "run"
    engine, code = start(compact, out, SplittingEngine, detach="fragments", stop="end_time", end_time=2.0)
    assert code == EXIT_DONE
    frags = pd.read_csv(out / "fragments.csv")
    p0 = FakeEngine.load(compact / "state.yade.gz").pos
    n_top = int((p0[:, 2] > p0[:, 2].max() - 1e-6).sum())
    # the fake DEM's affine expansion also opens contacts of the less swollen spheres: singles come off too
    top_piece = frags[frags["particles"] == n_top]
    assert len(top_piece) == 1 and (frags.drop(top_piece.index)["particles"] < n_top).all()
    assert (frags["particles"] == frags[[c for c in frags if c.startswith("particles_")]].sum(axis=1)).all()
    ts = pd.read_csv(out / "timeseries.csv")
    last = ts.iloc[-1]
    # dry mass: the tablet's share and the carried-away fragment's make the whole
    assert last["largest_fragment_mass_fraction"] + last["carried_away_fraction"] == pytest.approx(1.0, abs=1e-12)
    assert last["carried_away_fraction"] == pytest.approx(frags["mass_fraction"].sum(), rel=1e-12)
    # the parked spheres are frozen apart (no contacts), outside the domain, and no longer swell
    snap = np.load(out / pd.read_csv(out / "snapshots" / "index.csv")["file"].iloc[-1])
    away = snap["carried_away"]
    top = p0[:, 2] > p0[:, 2].max() - 1e-6
    assert away[top].all() and away.sum() == frags["particles"].sum() and engine.frozen[away].all()
    assert not np.isin(np.flatnonzero(away), snap["contact_pair"]).any()
    res = load_manifest(out, required=True)["results"]
    assert res["fragments_carried_away"] == len(frags)
    assert res["carried_away_fraction_final"] == last["carried_away_fraction"]
    assert res["disintegration_time_s"] is None  # the tablet keeps most of its mass
    # the report draws the break-up from the time series and fragments.csv
    from analysis.report import build_report

    html = build_report([out], out=tmp_path / "report.html").read_text()
    assert "Break-up" in html and (out / "analysis" / "fig_break_up.png").is_file()


def test_a_run_stops_once_disintegrated_and_reports_the_time(compact, tmp_path):
    class Crumbling(FakeEngine):  # every sphere moves apart from every other at the 4th DEM call
        def run(self, steps):
            super().run(steps)
            if self.runs == 4:
                self._ref[0][:] = self._ref[0] * 10.0
                self.pos[:] = self._ref[0]

    out = tmp_path / "run"
    _, code = start(compact, out, Crumbling, detach="fragments", stop="disintegrated", end_time=50.0)
    assert code == EXIT_DONE
    res = load_manifest(out, required=True)["results"]
    ts = pd.read_csv(out / "timeseries.csv")
    assert res["stop_reason"].startswith("disintegrated")
    assert ts["largest_fragment_mass_fraction"].iloc[-1] < 0.1 <= ts["largest_fragment_mass_fraction"].iloc[-2]
    assert ts["time_s"].iloc[-2] < res["disintegration_time_s"] <= ts["time_s"].iloc[-1]
    assert res["time_to_50pct_carried_away_s"] <= ts["time_s"].iloc[-1]


def test_with_the_model_off_nothing_is_carried_away_and_a_disintegration_stop_is_refused(compact, tmp_path):
    out = tmp_path / "run"
    engine, code = start(compact, out, SplittingEngine, stop="end_time", end_time=1.0)
    assert code == EXIT_DONE and engine.sticky and not engine.frozen.any()
    assert not (out / "fragments.csv").exists()
    ts = pd.read_csv(out / "timeseries.csv")
    assert (ts["carried_away_fraction"] == 0).all() and ts["bonds_intact_fraction"].isna().all()
    with pytest.raises(ParameterError, match="stop = 'disintegrated'"):
        DisintegrationRun(dict(state=str(compact), out=str(tmp_path / "x"), stop="disintegrated"), "test")


def test_a_resumed_break_up_run_keeps_its_ledger_and_its_fragments(compact, tmp_path):
    from testdata.fake_engine import Interrupted

    class SplitThenKilled(SplittingEngine):  # killed after the split: the resumed run has a fragment to carry on
        def run(self, steps):
            if self.runs == self.split_at_run + 100:  # a few updates (of about 20 DEM calls each) later
                raise Interrupted("killed")
            super().run(steps)

    whole = tmp_path / "whole"
    start(compact, whole, SplittingEngine, wet_bonds=1, stop="end_time", end_time=1.5, checkpoint_every=1)
    cut = tmp_path / "cut"
    with pytest.raises(Interrupted):
        start(compact, cut, SplitThenKilled, wet_bonds=1, stop="end_time", end_time=1.5, checkpoint_every=1)
    _, code = start(compact, cut, FakeEngine, wet_bonds=1, stop="end_time", end_time=1.5, checkpoint_every=1, resume=1)
    assert code == EXIT_DONE
    assert "resumed from" in (cut / "log.txt").read_text()
    a, b = pd.read_csv(whole / "fragments.csv"), pd.read_csv(cut / "fragments.csv")
    pd.testing.assert_frame_equal(a, b)
    ta, tb = pd.read_csv(whole / "timeseries.csv"), pd.read_csv(cut / "timeseries.csv")
    cols = ["time_s", "largest_fragment_mass_fraction", "carried_away_fraction", "bonds_intact_fraction"]
    pd.testing.assert_frame_equal(ta[cols], tb[cols])


def test_a_ranking_of_formulations_run_with_the_wet_bond_model_goes_by_the_disintegration_time():
    from tablet.compare import RANKING_COLUMNS, rank

    def row(name, t_max, t_dis, confirmed=True):
        r = dict.fromkeys([c for c in RANKING_COLUMNS if c != "rank"], "")
        r.update(formulation=name, t_max_s=t_max, maximum_confirmed=confirmed, disintegration_time_s=t_dis)
        return r

    broken = rank([row("slow", 5.0, 40.0), row("never", 1.0, "never"), row("fast", 9.0, 12.5)])
    assert list(broken["formulation"]) == ["fast", "slow", "never"] and list(broken["rank"]) == [1, 2, 3]
    # one without the model: no break-up to compare, so the swelling maximum ranks, as before
    mixed = rank([row("a", 5.0, 40.0), row("b", 3.0, "-"), row("c", 1.0, 2.0, confirmed=False)])
    assert list(mixed["formulation"]) == ["b", "a", "c"]


def test_the_break_up_study_plan_fixes_its_settings_and_halves_what_the_convergence_check_halves(tmp_path):
    from campaigns import break_up
    from disintegration.config import DEFAULTS

    plan = break_up.disintegration_plan(tmp_path)
    assert not any(n.startswith("force_w") for n in plan)  # the force rule failed its check before a study
    for rule in ("static",):
        study = {n: p for n, p in plan.items() if n.startswith(f"{rule}_w")}
        assert len(study) == len(break_up.SETTINGS) * len(break_up.FORMULATIONS)
        for p in study.values():  # one setting for every formulation: nothing chosen per formulation
            assert p["wet_bonds"] and p["stop"] == "disintegrated" and p["hold_rule"] == rule
            assert {k: p[k] for k in ("wet_bond_factor", "wet_bond_time")} in break_up.SETTINGS.values()
    # the first rule's runs, named (their manifests predate hold_rule: PREDATES reads them as the first rule)
    first = {n: p for n, p in plan.items() if not n.startswith(("force_", "static_")) and n != "small_realtime"}
    assert all(p["hold_rule"] == "pressed" for p in first.values())
    assert plan["small_realtime"]["hold_rule"] == "force"  # the static rule needs relaxed packings
    # the half-step and half-tolerance runs are the config's own convergence variants of the defaults
    from types import SimpleNamespace

    from disintegration import config

    defaults = SimpleNamespace(**DEFAULTS, as_dict=lambda: dict(DEFAULTS))
    for prefix in ("", "force_", "static_"):
        for name, what in ((f"{prefix}small_half_step", "step"), (f"{prefix}small_half_tol", "tol")):
            halved = config._halved(defaults, what)
            changed = {k for k in halved if halved[k] != DEFAULTS[k]}
            assert changed and all(plan[name][k] == halved[k] for k in changed)
            base = plan[f"{prefix}small"]
            # the half tolerance as first run: the hold threshold followed it (hold_force_fraction, tied)
            tied = {"hold_force_fraction"} if what == "tol" else set()
            assert {k for k in plan[name] if plan[name][k] != base.get(k)} - {"out"} == changed | tied
            if tied:
                assert plan[name]["hold_force_fraction"] == halved["relax_tol"] * DEFAULTS["relax_force_floor"]
    # the check of the default since: the config's own half tolerance, the threshold at its default
    fixed = plan[break_up.replicate_name(5, break_up.FIXED_HOLD)]
    halved = config._halved(defaults, "tol")
    assert {k for k in fixed if fixed[k] != plan["static_small"].get(k)} - {"out"} == {"relax_tol"}
    assert (
        fixed["relax_tol"] == halved["relax_tol"] and halved["hold_force_fraction"] == DEFAULTS["hold_force_fraction"]
    )


def test_the_study_states_the_literature_trends_only_from_what_the_runs_give():
    from campaigns import break_up

    times = [50.0, 30.0, 20.0, 40.0, 25.0, float("nan")]  # e10, e15, e22, CCS2, CCS5, CCS8 (never)
    df = pd.DataFrame(
        {"setting": ["s"] * 6, "formulation": list(break_up.FORMULATIONS), "disintegration_time_s": times}
    )
    ccs, por = break_up.trend_text(df)
    assert "never (by 90 s): PH101_CCS8" in ccs and ccs.endswith("a minimum at 5 %, as the literature.")
    assert "PH101_CCS5 25.0 s < PH101_CCS2 40.0 s" in ccs
    assert por.endswith("faster with more porosity.")
    df.loc[df.formulation == "PH101_CCS5", "disintegration_time_s"] = 45.0
    assert break_up.trend_text(df)[0].endswith("no minimum at 5 %.")
    assert break_up.trend_text(df.iloc[:4]) == [break_up.trend_text(df)[1]]  # the CCS series incomplete: no claim
    # times within 5 % of each other are not ordered, and no minimum is claimed from them
    df.loc[df.formulation == "PH101_CCS5", "disintegration_time_s"] = 39.99
    ccs = break_up.trend_text(df)[0]
    assert "PH101_CCS5 40.0 s ~ PH101_CCS2 40.0 s" in ccs and ccs.endswith("(5 % within 5 % of a neighbour).")
    assert break_up.ranking_text(df)[0].startswith("- `s`: PH101_e22 20.0 s < PH101_e15 30.0 s < PH101_CCS5 40.0 s ~ ")
    df["disintegration_time_s"] = float("nan")
    assert [x.rsplit(": ", 1)[1] for x in break_up.trend_text(df)] == ["none disintegrated."] * 2


def test_the_replicate_criterion_holds_fails_or_is_undecided_as_fixed_before_the_runs():
    from pathlib import Path

    from campaigns import break_up

    verdict, mean, se = break_up.replicate_verdict([1.0, -2.0, 3.0, 0.0])
    assert verdict == "holds" and mean == pytest.approx(0.5) and se == pytest.approx(1.0408, rel=1e-3)
    assert break_up.replicate_verdict([-6.0, -7.0, -5.5, -6.5])[0] == "fails"
    # a mean within 5 % but scattered: not two standard errors from the limit
    assert break_up.replicate_verdict([-9.0, 6.0, -8.0, 3.0])[0] == "undecided"
    assert break_up.replicate_verdict([1.0, float("nan")])[0] == "undecided"  # one seed is no ensemble
    # every replicate run is the static default, half step or half tolerance of its own seed's compact
    plan = break_up.disintegration_plan(Path("/nonexistent"))
    for seed in break_up.REPLICATE_SEEDS:
        base = plan[break_up.replicate_name(seed)]
        assert base["hold_rule"] == "static" and base["state"].endswith(break_up.small_compact_name(seed))
        for suffix, ref in (("_half_step", "static_small_half_step"), ("_half_tol", "static_small_half_tol")):
            p = plan[break_up.replicate_name(seed, suffix)]
            assert {k: v for k, v in p.items() if k not in ("out", "state")} == {
                k: v for k, v in plan[ref].items() if k not in ("out", "state")
            }
    comp = break_up.compaction_plan(Path("/nonexistent"))
    assert {comp[break_up.small_compact_name(s)]["seed"] for s in (5,) + break_up.REPLICATE_SEEDS} == {5, 6, 7, 8}


def test_a_section_regenerated_without_the_run_folders_keeps_the_committed_rows_and_says_so(tmp_path, capsys):
    from campaigns import break_up
    from campaigns.plans import Record

    csv = tmp_path / "break_up.csv"
    rows = [
        {"hold_rule": "static", "setting": "static_w0_tau5", "formulation": "PH101_e15", "dem_steps": 157201},
        {"hold_rule": "static", "setting": "static_w0_tau5", "formulation": "PH101_e22", "dem_steps": 135826},
        # a row written while its run was still going: no measurement, so not part of the record
        {"hold_rule": "static", "setting": "static_w0_tau5", "formulation": "PH101_e10", "dem_steps": math.nan},
    ]
    pd.DataFrame(rows).assign(disintegration_time_s=[71.0, 66.8, math.nan]).to_csv(csv, index=False)
    record = Record(csv, ("setting", "formulation"), measured="dem_steps")
    df, pending = break_up.table(tmp_path / "empty", record)
    assert df.set_index("formulation")["disintegration_time_s"].to_dict() == {"PH101_e15": 71.0, "PH101_e22": 66.8}
    assert "static_w0_tau5_PH101_e10" in pending and "static_w0_tau5_PH101_e15" not in pending
    assert sorted(record.used) == [("static_w0_tau5", "PH101_e15"), ("static_w0_tau5", "PH101_e22")]
    assert record.text("study rows")[0].startswith("2 study rows are kept from the committed table")
    assert Record(tmp_path / "absent.csv", "run").rows == {} and Record(csv, "run").text() == []
    # per-packing cells: a recorded time stands in for a run whose folder is gone, an empty one stays pending
    rep_csv = tmp_path / "replicates.csv"
    pd.DataFrame(
        {"seed": [5], "default_disintegration_time_s": [10.0], "half_tol_disintegration_time_s": [9.0]}
    ).to_csv(rep_csv, index=False)
    rep, rep_pending = break_up.replicates(tmp_path / "empty", Record(rep_csv, "seed"))
    first = rep.set_index("seed").loc[5]
    assert first["half_tol_vs_default_pct"] == pytest.approx(-10.0) and math.isnan(first["half_step_vs_default_pct"])
    assert "static_small_half_step" in rep_pending and "static_small" not in rep_pending
    # a run with one row per measure keeps all of them (the calibrated validation table)
    from campaigns import disintegration_calibrated as dc

    cal = tmp_path / "calibrated.csv"
    name = dc.run_name("PH101_CCS2", "model")
    pd.DataFrame({"run": [name, name], "measure": ["front_face", "holder"], "dem_steps": [10, 10]}).to_csv(
        cal, index=False
    )
    df, missing = dc.table(tmp_path / "empty", Record(cal, "run", measured="dem_steps"))
    assert list(df["measure"]) == ["front_face", "holder"] and name not in missing
    assert len(missing) == len(dc.disintegration_plan(tmp_path / "empty")) - 1
    # a recorded run is not re-run by the campaign, unless named
    from campaigns.plans import run_one

    p = {"out": str(tmp_path / "a"), "state": str(tmp_path / "no_compact")}
    run_one("t", "disintegrate.py", "a", p, tmp_path, 1, None, recorded={"a"})
    assert capsys.readouterr().out == ""
    run_one("t", "disintegrate.py", "a", p, tmp_path, 1, "a", recorded={"a"})
    assert "its compact" in capsys.readouterr().out


def test_a_campaign_interrupted_announces_no_run_it_will_not_start(tmp_path, capsys, monkeypatch):
    import launch.process as lp
    from campaigns import plans

    monkeypatch.setattr(plans, "finished", lambda p: None)  # not run yet
    monkeypatch.setattr(plans, "finished_with", lambda state, extra: {"kind": "compaction"})  # its compact is there
    monkeypatch.setattr(plans, "run_script", lambda *a, **k: pytest.fail("started after the interrupt"))
    lp._INTERRUPTED.set()  # as the SIGTERM handler of interrupt_on_signals leaves it
    try:
        with pytest.raises(lp.Interrupted, match="a not started"):
            plans.run_one("t", "disintegrate.py", "a", {"out": str(tmp_path / "a"), "state": "c"}, tmp_path, 1, None)
    finally:
        lp._INTERRUPTED.clear()
    assert "running" not in capsys.readouterr().out


def test_the_larger_tablets_check_runs_each_packings_default_half_step_and_half_tolerance(tmp_path):
    from campaigns import break_up as b
    from campaigns.plans import Record
    from disintegration.config import DEFAULTS

    plan, comp = b.disintegration_plan(tmp_path), b.compaction_plan(tmp_path)
    study = {k: v for k, v in plan[f"static_{b.SMALL_SETTING}_{b.LARGER_FORMULATION}"].items() if k != "out"}
    for seed in b.LARGER_SEEDS:
        default = plan[b.larger_name(seed)]
        assert {k: v for k, v in default.items() if k not in ("out", "state")} == {
            k: v for k, v in study.items() if k != "state"
        }
        assert default["state"] == str(tmp_path / b.larger_compact_name(seed))
        assert comp[b.larger_compact_name(seed)]["seed"] == seed
        half_tol = plan[b.larger_name(seed, "_half_tol")]
        assert half_tol["relax_tol"] == DEFAULTS["relax_tol"] / 2 and "hold_force_fraction" not in half_tol
        assert plan[b.larger_name(seed, "_half_step")]["dt_max"] == DEFAULTS["dt_max"] / 2
    assert plan[b.larger_name(b.SEED)]["state"] == study["state"]  # seed 1 is the study's own compact
    # the verdict, from recorded times: every packing 2 % later at half step and half tolerance holds
    csv = tmp_path / "larger.csv"
    rows = {"seed": list(b.LARGER_SEEDS), "default_disintegration_time_s": [10.0, 11.0, 9.0, 10.5, 9.5, 10.0]}
    rows["half_step_disintegration_time_s"] = [t * 1.02 for t in rows["default_disintegration_time_s"]]
    rows["half_tol_disintegration_time_s"] = [
        t * (1.02 + 0.002 * i) for i, t in enumerate(rows["default_disintegration_time_s"])
    ]
    pd.DataFrame(rows).to_csv(csv, index=False)
    df, pending = b.larger(tmp_path / "empty", Record(csv, "seed"))
    assert pending == [] and b.larger_converged((df, pending)) is True
    assert df["half_step_vs_default_pct"].to_numpy() == pytest.approx(2.0)
    assert "half tol +2.5 +- 0.2 % (**holds**; bound 2.8 %, 6 of 6 later)" in b.larger_text(df, pending)[0]
    # a packing whose half tolerance is missing is pending, and there is no verdict yet
    pd.DataFrame(rows).assign(half_tol_disintegration_time_s=[10.2] * 5 + [math.nan]).to_csv(csv, index=False)
    df, pending = b.larger(tmp_path / "empty", Record(csv, "seed"))
    assert pending == [b.larger_name(b.LARGER_SEEDS[-1], "_half_tol")] and b.larger_converged((df, pending)) is None


def test_the_lead_says_what_the_larger_tablet_decides_once_it_has_a_verdict():
    from campaigns import break_up as b

    conv = pd.DataFrame(
        {"run": ["static_small_half_step", "static_small_half_tol"], "disintegration_time_vs_default_pct": [0.5, 6.0]}
    )
    held = b.lead_text(conv, {"fixed": False, "larger": True}, "SMALL SUMMARY", "LARGER SUMMARY")[0]
    assert "**the convergence check holds on the larger tablet" in held
    assert "LARGER SUMMARY. On the 300-sphere tablet (16 packings): SMALL SUMMARY." in held
    assert "larger than 5 % are the model's" in held
    missed = b.lead_text(conv, {"fixed": False, "larger": False}, "SMALL SUMMARY", "LARGER SUMMARY")[0]
    assert "**not shown converged on the larger tablet" in missed
    # while the larger tablet is pending, the 300-sphere tablet's verdict stands
    pending = b.lead_text(conv, {"fixed": False, "larger": None}, "SMALL SUMMARY")[0]
    assert "not shown converged over 16 packings" in pending and "larger tablet" not in pending


def test_the_study_summary_counts_the_converged_rules_settings_that_give_each_trend():
    from campaigns import break_up as b

    nan = float("nan")
    rows = []
    for setting, times in (("static_a", [50.0, 30.0, 20.0, 40.0, 25.0, 45.0]), ("static_b", [nan] * 6)):
        rows += [
            {"hold_rule": "static", "setting": setting, "formulation": f, "disintegration_time_s": t}
            for f, t in zip(b.FORMULATIONS, times)
        ]
    rows.append({"hold_rule": "pressed", "setting": "c", "formulation": "PH101_e10", "disintegration_time_s": 1.0})
    (line, _) = b.trend_summary(pd.DataFrame(rows))
    assert line.startswith("Over the 2 settings of the `static` rule (the converged one): the literature's CCS minimum")
    assert "at 5 % comes out in 1 of 2, faster with more porosity in 1 of 2, and in 1 of 2 no tablet" in line
    assert b.trend_summary(pd.DataFrame(rows[-1:])) == []
