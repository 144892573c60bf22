"""core.montecarlo: the virtual stand against the budget rules (small runs; the big table is
tests/bench/bench_montecarlo.py)."""
import json
import subprocess
import sys

import pytest
from staralign.core import budget as B
from staralign.core import montecarlo as MC
from staralign.core.rotations import DEG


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


def test_cli_montecarlo_smoke():
    r = subprocess.run([sys.executable, "-m", "staralign.app.cli", "montecarlo", "--runs", "3",
                        "--study", "chains", "--json"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["chains"]["n_runs"] == 3 and len(doc["chains"]["paths"]) == 4
    r = subprocess.run([sys.executable, "-m", "staralign.app.cli", "montecarlo", "--runs", "1"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
