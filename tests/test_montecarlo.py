"""sim.montecarlo: the virtual stand against the budget rules (small runs; the big table is
tests/bench/bench_montecarlo.py)."""
import json

import pytest
from staralign.core import budget as B
from staralign.core.rotations import DEG
from staralign.sim import montecarlo as MC


@pytest.fixture(scope="module")
def cross14():
    return MC.internal_frame_case(14, 1.0, 20.0, n_runs=50, seed=3)


def test_internal_frame_xy_follows_the_rule_and_roll_does_not(cross14):
    c = cross14
    assert c.used == 14 and abs(c.reach_deg - 4.0) < 0.05  # the 1-degree cross: 4 deg reach
    rule = B.internal_frame_sigma(1.0, 3.0, 14, 20 * DEG)
    assert c.rule_xy == pytest.approx(rule.xy) and c.rule_z_fov == pytest.approx(rule.z)
    assert c.mc_xy == pytest.approx(c.rule_xy, rel=0.25)
    assert c.mc_xy == pytest.approx(c.solver_xy, rel=0.25)
    # the paper's roll rule with phi = FOV is optimistic for this scan by a factor > 3
    assert c.z_over_rule_fov > 3.0
    # with phi = twice the RMS off-axis angle it is right within the Monte Carlo scatter
    assert c.mc_z == pytest.approx(c.rule_z_rms, rel=0.3)
    assert c.mc_z == pytest.approx(c.solver_z, rel=0.3)


def test_stretched_cross_brings_the_roll_closer_to_the_rule(cross14):
    step = MC.edge_step(14, 20.0)
    assert step == pytest.approx(0.9 * 10.0 / 4)
    c = MC.internal_frame_case(14, step, 20.0, n_runs=50, seed=3)
    assert c.reach_deg == pytest.approx(9.0, abs=0.1)
    assert c.mc_z < 0.6 * cross14.mc_z
    assert 1.2 < c.z_over_rule_fov < cross14.z_over_rule_fov


def test_points_outside_the_field_are_dropped():
    c = MC.internal_frame_case(26, 1.0, 10.0, n_runs=5, seed=1)
    assert c.used < 26 and c.reach_deg < 5.0


def test_chain_study_is_calibrated():
    st = MC.chain_study(30, seed=2)
    assert {(p.instrument, p.path) for p in st.paths} == {
        ("st1", "cube"), ("st1", "mount"), ("st2", "cube"), ("st2", "mount")}
    for p in st.paths:
        assert 1.8 < p.nees < 4.5, p
        assert p.mc_xy == pytest.approx(p.predicted_xy, rel=0.4)
    mount = next(p for p in st.paths if p.path == "mount")
    cube = next(p for p in st.paths if p.path == "cube")
    assert mount.predicted_z > cube.predicted_z + 15  # the 7"/28" interface twice
    assert st.difference_rejection_rate <= 0.1
    assert 1.8 < st.difference_chi2_mean < 4.5


def test_cli_montecarlo_smoke(run_cli):
    r = run_cli("montecarlo", "--runs", "3", "--study", "chains", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["chains"]["n_runs"] == 3 and len(doc["chains"]["paths"]) == 4
    r = run_cli("montecarlo", "--runs", "1")
    assert r.returncode == 2


# ------------------------------------------------------------------ budget --monte-carlo

@pytest.fixture(scope="module")
def budget_mc():
    return MC.budget_study(B.paper_budget(), 12, seed=4, variants=["low"])


def test_budget_study_simulates_the_budgets_own_parameters(budget_mc):
    st = budget_mc
    p = st.params["low"]
    assert (p["points"], p["repeats"], p["fov_deg"]) == (14, 1, 20.0)
    assert p["star_sigma"] == pytest.approx(1.0) and p["theodolite_sigma"] == pytest.approx(3.0)
    mf = B.evaluate(B.paper_budget(), "low")["mount_frame"]
    assert p["seat_interface"] == pytest.approx((mf.xy * 2 ** 0.5, mf.z * 2 ** 0.5))
    model = B.evaluate(B.paper_budget(), "low")
    assert {r.result for r in st.rows} == set(MC.BUDGET_QUANTITIES)
    for r in st.rows:
        assert (r.model_xy, r.model_z) == pytest.approx((model[r.result].xy, model[r.result].z))
        # measured errors at the level the solver / propagation predicts
        assert r.mc_xy == pytest.approx(r.predicted_xy, rel=0.45), r
        assert r.mc_z == pytest.approx(r.predicted_z, rel=0.45), r
        if r.nees is not None:
            assert 1.5 < r.nees < 5.0, r
    inf = st.row("internal_frame", "low")
    assert inf.mc_xy == pytest.approx(inf.model_xy, rel=0.35)  # the direction rule holds
    # the roll rule: far off for the paper's 1-degree cross, right for a ring at the FOV edge
    assert st.scans["low"].z_over_rule_fov > 2.5
    ring = st.rings["low"]
    assert ring.layout == "ring" and ring.reach_deg == pytest.approx(9.0, abs=0.05)
    assert 0.7 < ring.z_over_rule_fov < 1.45
    assert ring.solver_z == pytest.approx(ring.rule_z_reach, rel=0.1)  # phi = 2 x radius: exact


def test_budget_study_follows_what_ifs():
    b = B.apply_overrides(B.paper_budget(), ["points=26", "theodolite=1.5", "repeats=2"])
    st = MC.budget_study(b, 3, seed=1, variants=["low"])
    p = st.params["low"]
    assert (p["points"], p["repeats"], p["theodolite_sigma"]) == (26, 2, 1.5)
    c = st.scans["low"]
    assert c.used == 26 and c.repeats == 2
    # solver-predicted sigma of the scan follows the better theodolite and the bigger scan
    base = MC.budget_study(B.paper_budget(), 3, seed=1, variants=["low"]).scans["low"]
    assert c.solver_xy < 0.6 * base.solver_xy and c.solver_z < 0.5 * base.solver_z
    with pytest.raises(B.BudgetError, match="points >= 5"):
        MC.budget_study(B.apply_overrides(B.paper_budget(), ["points=3"]), 3)
    with pytest.raises(B.BudgetError, match="at least 2 runs"):
        MC.budget_study(B.paper_budget(), 1)
