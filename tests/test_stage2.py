"""Stage II (core.stage2) on the virtual stand: variants 1 and 2 against truth, the cube and
mount chains, their consistency test with and without a 60" bias, propagation, CLI."""
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from staralign.core import stage2 as S2
from staralign.core.rotations import ARCSEC
from staralign.core.solver import solve
from staralign.core.transition import Transition
from staralign.sim import stage2 as S2sim


def err(est, truth):
    return Rotation.from_matrix(est.T @ truth).as_rotvec() / ARCSEC


def campaign(seed, sc=None, noise_free=False, interface=(0.0, 0.0), sc_stage1=None):
    sc = sc if sc is not None else S2sim.make_spacecraft(seed, interface_arcsec=interface)
    s1sc = sc_stage1 if sc_stage1 is not None else sc
    s1 = [S2sim.simulate_stage1(s1sc, i, seed, noise_free=noise_free) for i in sc.instruments]
    v1 = S2sim.simulate_variant1(sc, seed, noise_free=noise_free)
    v2, cals = S2sim.simulate_variant2(sc, seed, noise_free=noise_free)
    return sc, s1, v1, v2, cals


@pytest.fixture(scope="module")
def exact():
    return campaign(5, noise_free=True)


@pytest.fixture(scope="module")
def noisy():
    return campaign(11)


def test_layouts_use_stations_sightings_and_two_faces_per_cube(exact):
    sc, s1, v1, v2, cals = exact
    theos = {t.id for t in v1.theodolites}
    assert theos == {"T1@S1", "T2@S1", "T1@S2", "T2@S2"} and v1.reference == "T1@S1"
    pairs = {(o.theodolite, o.target) for o in v1.observations if o.type == "sighting"}
    assert ("T2@S1", "T1@S2") in pairs and ("T1@S2", "T2@S1") in pairs
    assert not v1.instruments and not any(o.type == "star" for o in v1.observations)
    for s in (v1, v2):
        faces = {}
        for o in s.observations:
            if o.type == "autocollimation":
                faces.setdefault(o.frame, set()).add(o.face)
        assert set(faces) == ({"sc.cube", "st1.cube", "st2.cube"} if s is v1 else
                              {"sc.cube", "sim1.cube", "sim2.cube"})
        assert all(len(f) >= 2 for f in faces.values())
    cal_faces = {(o.frame, o.face) for o in cals[0].observations if o.type == "autocollimation"}
    assert ("sim1.mount", "+Z") in cal_faces and ("sim1.mount", "-X") in cal_faces
    assert v2.meta["seats"] == {"st1": "sim1", "st2": "sim2"}
    assert v1.meta["body"]["realised_by"] == "sc.cube"


def test_noise_free_variants_and_chains_are_exact(exact):
    sc, s1, v1, v2, cals = exact
    sol = solve(v1)
    for i in sc.instruments:
        t = sol.transition(f"{i}.cube", "sc.cube")
        assert np.abs(err(t.matrix, sc.transition(f"{i}.cube", "sc.cube"))).max() < 1e-6
    sol2 = solve(v2)
    t = sol2.transition("sim1.cube", "sim2.cube")
    assert np.abs(err(t.matrix, sc.transition("sim1.cube", "sim2.cube"))).max() < 1e-6
    solc = solve(cals[1])
    t = solc.transition("sim2.mount", "sim2.cube")
    assert np.abs(err(t.matrix, sc.transition("sim2.mount", "sim2.cube"))).max() < 1e-6
    rep = S2.chains(S2.network_from_sessions(s1, [v1, v2, *cals]))
    for ch in rep.chains:
        tr = S2sim.truth_chain(sc, ch.instrument)
        assert np.abs(err(ch.cube.transition.matrix, tr)).max() < 1e-6
        assert np.abs(err(ch.mount.transition.matrix, tr)).max() < 1e-6
        assert ch.chi2 < 1e-6
    byname = {b.name: b for b in rep.links}
    m = byname["M[st2.mount <- st1.mount]"].transition.matrix
    assert np.abs(err(m, sc.transition("st1.mount", "st2.mount"))).max() < 1e-6
    m = byname["M[body <- st2.cube]"].transition.matrix
    assert np.abs(err(m, sc.transition("st2.cube", "body"))).max() < 1e-6
    for k in (1, 2):  # variant 2: the seat simulators' own calibration is reported
        b = byname[f"M[sim{k}.cube <- sim{k}.mount] (seat simulator)"]
        assert b.path == [f"sim{k}.mount", f"sim{k}.cube"]
        t = b.transition
        assert (t.src, t.dst) == (f"sim{k}.mount", f"sim{k}.cube")
        assert np.abs(err(t.matrix, sc.transition(t.src, t.dst))).max() < 1e-6


def test_noisy_results_within_a_few_sigma(noisy):
    sc, s1, v1, v2, cals = noisy
    rep = S2.chains(S2.network_from_sessions(s1, [v1, v2, *cals]))
    assert [c.instrument for c in rep.chains] == ["st1", "st2"]
    for ch in rep.chains:
        tr = S2sim.truth_chain(sc, ch.instrument)
        for p in (ch.cube, ch.mount):
            t = p.transition
            assert (t.src, t.dst, t.axes) == (ch.internal, "body", ch.internal)
            sig = np.sqrt(np.diag(t.cov)) / ARCSEC          # internal axes
            z = err(t.matrix, tr) / sig
            assert np.abs(z).max() < 4.0, (ch.instrument, p.path, z)
            # not noise-free: the errors are real, at the arcsecond level
            assert np.abs(err(t.matrix, tr)).max() > 0.5
        assert ch.consistent and ch.p_value > 1e-3
        # roll of the internal frame (largest error, shared) cancels in the difference
        sd = np.sqrt(np.diag(ch.cov_difference)) / ARCSEC
        assert sd[2] < 0.5 * np.sqrt(ch.cube.transition.cov[2, 2]) / ARCSEC
    for b in rep.links:
        a, c = b.path[0], b.path[-1]
        t = b.transition
        assert (t.src, t.dst, t.axes) == (a, c, a)
        z = err(t.matrix, sc.transition(a, c)) / (np.sqrt(np.diag(t.cov)) / ARCSEC)
        assert np.abs(z).max() < 4.0, (b.name, z)


def test_nees_of_stage2_links_over_noise_draws():
    sc = S2sim.make_spacecraft(2)
    nees = []
    for k in range(40):
        sol = solve(S2sim.simulate_variant1(sc, 2, noise_seed=1000 + k))
        t = sol.transition("st1.cube", "sc.cube")
        e = err(t.matrix, sc.transition("st1.cube", "sc.cube")) * ARCSEC
        nees.append(e @ np.linalg.solve(t.cov, e))
    assert 2.0 < np.mean(nees) < 4.2


def test_60_arcsec_bias_in_one_link_is_detected():
    sc = S2sim.make_spacecraft(8)
    biased = sc.copy()
    # the Stage I bracket seat of st1 is 60" off about its X axis: M[mount <- int] is biased
    rot60 = Rotation.from_rotvec([60 * ARCSEC, 0, 0]).as_matrix()
    biased.attitude["st1.mount.stage1"] = rot60 @ biased.attitude["st1.mount.stage1"]
    _, s1, v1, v2, cals = campaign(8, sc=sc, sc_stage1=biased)
    rep = S2.chains(S2.network_from_sessions(s1, [v1, v2, *cals]))
    st1, st2 = rep.chain("st1"), rep.chain("st2")
    assert not st1.consistent and st1.p_value < 1e-4
    assert st2.p_value > 1e-3  # untouched instrument (p < 0.01 happens 1 % of the time)
    # the difference shows the bias about (mostly) the internal X axis
    d = st1.difference_rad / ARCSEC
    assert abs(d[0]) > 35 and abs(d[0]) > abs(d[1])
    # the same data unbiased: consistent
    _, s1u, *_ = campaign(8, sc=sc)
    rep_u = S2.chains(S2.network_from_sessions(s1u, [v1, v2, *cals]))
    assert rep_u.chain("st1").consistent
    # a 60" bias injected into a Stage II link (variant 1) is detected as well
    net = S2.network_from_sessions(s1u, [v1, v2, *cals])
    net.bias("st2.cube", "sc.cube", [0, 60 * ARCSEC, 0])
    assert not S2.chains(net).chain("st2").consistent


def test_propagation_matches_finite_differences(noisy):
    sc, s1, v1, v2, cals = noisy
    net = S2.network_from_sessions(s1, [v1, v2, *cals])
    path = net.find_path("st1.internal", "body", exclude={"st1.cube"})
    assert path[:2] == ["st1.internal", "st1.mount"] and "sim1.cube" in path
    m0, J = net.compose(path)
    links = [lk for g in net.groups for lk in g.links]
    eps = 1e-6
    for k, lk in enumerate(links):
        for a in range(3):
            save = lk.transition
            e = np.zeros(3)
            e[a] = eps
            lk.transition = Transition(save.src, save.dst,
                                       save.matrix @ Rotation.from_rotvec(e).as_matrix())
            m1, _ = net.compose(path)
            lk.transition = save
            col = Rotation.from_matrix(m0.T @ m1).as_rotvec() / eps
            assert np.allclose(col, J[:, 3 * k + a], atol=1e-5)


def test_stage1_results_document_round_trip(tmp_path, noisy):
    sc, s1, *_ = noisy
    groups = S2.stage1_groups(s1[0])
    assert {(lk.src, lk.dst) for lk in groups[0].links} == {("st1.internal", "st1.cube"),
                                                             ("st1.internal", "st1.mount")}
    c = groups[0].cov
    assert c.shape == (6, 6) and abs(c[2, 5]) > 0.5 * np.sqrt(c[2, 2] * c[5, 5])  # shared roll
    p = tmp_path / "s1.json"
    p.write_text(json.dumps(S2.stage1_results_doc(groups)))
    stage, back = S2.groups_from_file(p)
    assert stage == "1" and np.allclose(back[0].cov, c)
    assert np.allclose(back[0].links[0].matrix, groups[0].links[0].matrix)


def test_cli_simulate_and_chain(tmp_path, run_cli):
    r = run_cli("simulate", "stage2", "--variant", "1", "--seed", "3", "--out", "a.json",
                "--stage1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = run_cli("simulate", "stage2", "--variant", "2", "--seed", "3", "--out", "b.json",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["a.json", "a.stage1-st1.json", "a.stage1-st2.json", "b.json",
                     "b.sim1.json", "b.sim2.json"]
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["format"] == "staralign.observations" and "spacecraft" in doc["truth"]
    r = run_cli("chain", *names, "--json", "--save-stage1", "s1.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    sc = S2sim.SpacecraftTruth.from_dict(doc["truth"]["spacecraft"])
    for ch in out["chains"]:
        assert ch["consistent"] is True
        for k in ("cube_path", "mount_path"):
            e = err(np.array(ch[k]["matrix"]), S2sim.truth_chain(sc, ch["instrument"]))
            assert np.all(np.abs(e) < 4 * np.array(ch[k]["sigma_arcsec"]))
            assert np.allclose(ch[k]["truth_error_arcsec"], e, atol=1e-6)
    r = run_cli("chain", "s1.json", "a.json", cwd=tmp_path)
    assert r.returncode == 0 and "via cube" in r.stdout and "no mount path" in r.stdout
    for b in out["stage2_links"]:
        e = err(np.array(b["matrix"]), sc.transition(b["path"][0], b["path"][-1]))
        assert np.allclose(b["truth_error_arcsec"], e, atol=1e-6)
        assert np.all(np.abs(e) < 4.5 * np.array(b["sigma_arcsec"])), b["name"]
    r = run_cli("chain", *names, cwd=tmp_path)
    assert r.returncode == 0 and "error vs the simulated truth" in r.stdout
    assert r.stdout.count("-> consistent") == 2
    r = run_cli("chain", "missing.json", cwd=tmp_path)
    assert r.returncode == 2 and "staralign chain" in r.stderr
    (tmp_path / "junk.txt").write_text("not json")
    for args, words in ((("chain", "junk.txt", "a.json"), "junk.txt: not a JSON document"),
                        (("chain", "a.json", "--interface", "7/x"), "expected D/R"),
                        (("simulate", "stage2", "--variant", "1", "--out", "no/such/dir.json"),
                         "cannot write")):
        r = run_cli(*args, cwd=tmp_path)
        assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_links_carry_their_block_and_a_bad_matrix_is_named(tmp_path, noisy):
    sc, s1, *_ = noisy
    g = S2.stage1_groups(s1[0])[0]
    sol = solve(s1[0])
    for k, lk in enumerate(g.links):
        t = lk.transition
        assert t.axes == t.src and np.array_equal(t.cov, g.cov[3 * k:3 * k + 3, 3 * k:3 * k + 3])
        # the marginal block of the joint covariance is the solver's own covariance
        assert np.allclose(t.cov, sol.transition(t.src, t.dst).cov_in(t.src), rtol=1e-9,
                           atol=1e-30)
    doc = S2.stage1_results_doc([g])
    doc["groups"][0]["links"][1]["matrix"][0][0] += 0.01
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(S2.Stage2Error, match=r"link group .* link 1: .*not a proper rotation"):
        S2.groups_from_file(p)
