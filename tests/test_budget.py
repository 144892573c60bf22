"""The error budget: every row of the paper's Tables 3-6, flags, what-ifs, the roll rule check."""
import copy
import json
import math

import pytest
from staralign.core import budget as B
from staralign.sim import budget_mc

sq = math.sqrt
DEG = math.pi / 180


@pytest.fixture(scope="module")
def paper():
    return B.paper_budget()


@pytest.fixture(scope="module")
def rows(paper):
    return {(r.id, r.variant): r for r in B.budget_rows(paper)}


def _fov(deg):
    return 2 / (deg * DEG)


# (id, variant): (computed xy, computed z, printed xy, printed z, flagged), computed by hand
# from each table's own printed components; low: Delta 10", FOV 20 deg; high: 100", 10 deg.
EXPECTED = {
    ("via_mount", "low"): (sq(15**2 + 17**2), sq(42**2 + 43**2), 25, 70, True),
    ("via_mount", "high"): (sq(16**2 + 17**2), sq(55**2 + 43**2), 25, 70, True),
    ("via_cube", "low"): (sq(8**2 + 11**2), sq(10**2 + 11**2), 14, 15, False),
    ("via_cube", "high"): (sq(9**2 + 11**2), sq(36**2 + 11**2), 14, 38, True),  # 14.2 -> 14
    ("via_internal", "low"): (sq(2) * 0.3, sq(2) * 1.5, 0.5, 3, False),
    ("via_internal", "high"): (sq(2) * 2.5, sq(2) * 33, 3.5, 47, True),  # 3.54 -> 3.5
    ("star_tracker", "low"): (10 / 40, 10 / 40 * _fov(20), 0.3, 1.5, False),
    ("star_tracker", "high"): (100 / 40, 100 / 40 * _fov(10), 2.5, 33, True),
    ("mount_from_int", "low"): (sq(1 + 2 * 49 + 2 * 64), sq(25 + 2 * 28**2 + 2 * 64), 15, 42,
                                True),
    ("mount_from_int", "high"): (sq(9 + 2 * 49 + 2 * 64), sq(35**2 + 2 * 28**2 + 2 * 64), 16, 55,
                                 False),
    ("body_from_mount", None): (sq(2 * 49 + 121 + 64), sq(2 * 28**2 + 121 + 64), 17, 43, True),
    ("cube_from_int", "low"): (sq(1 + 64), sq(25 + 64), 8, 10, True),
    ("cube_from_int", "high"): (sq(9 + 64), sq(35**2 + 64), 9, 36, False),
    ("body_from_cube", None): (11, 11, 11, 11, False),
    ("internal_frame", "low"): (sq(1 + 9) / sq(14), sq(1 + 9) / sq(14) * _fov(20), 1, 5, False),
    ("internal_frame", "high"): (sq(100 + 9) / sq(14), sq(109) / sq(14) * _fov(10), 3, 35, True),
    ("mount_frame", None): (5e-3 / 100 / B.ARCSEC / sq(3), 15e-3 / 75 / B.ARCSEC / sq(3), 7, 28,
                            True),
    ("transition6", None): (3 * sq(6), 3 * sq(6), 8, 8, False),
    ("transition12", None): (3 * sq(12), 3 * sq(12), 11, 11, False),
    ("theodolite", None): (3, 3, 3, 3, False),
    ("star_direction", "low"): (1, 1, 1, 1, False),
    ("star_direction", "high"): (10, 10, 10, 10, False),
}


@pytest.mark.parametrize("key", sorted(EXPECTED, key=str))
def test_every_table_row(rows, key):
    cxy, cz, pxy, pz, flag = EXPECTED[key]
    r = rows[key]
    assert r.computed.xy == pytest.approx(cxy, rel=1e-9)
    assert r.computed.z == pytest.approx(cz, rel=1e-9)
    assert (r.printed.xy, r.printed.z) == (pxy, pz)
    assert r.flag is flag
    assert r.diff == pytest.approx((pxy - cxy, pz - cz))


def test_all_rows_covered_and_dashes(rows):
    with_figures = {k for k, r in rows.items() if r.printed is not None}
    assert with_figures == set(EXPECTED)
    for rid in ("cube_frame", "cube_faces"):
        r = rows[(rid, None)]
        assert r.computed is None and r.printed is None and not r.flag
    assert {r.table for r in rows.values()} == {3, 4, 5, 6}


def test_rounding_rule():
    assert B.check_printed(B.Sigma(0.42, 2.12), B.Sigma(0.5, 3))[0] is False
    flag, diff, exp = B.check_printed(B.Sigma(3.54, 46.67), B.Sigma(3.5, 47))
    assert flag and exp == B.Sigma(3.6, 47)
    assert B.check_printed(B.Sigma.one(3.0), B.Sigma.one(3))[0] is False  # exact, no ceil+1
    assert B.check_printed(B.Sigma.one(2.0), B.Sigma.one(3))[0] is True  # too generous
    assert B.check_printed(None, B.Sigma.one(3))[0] is True


def test_helper_rules():
    assert B.theodolite_single() == pytest.approx(3.0)
    s = B.internal_frame_sigma(1, 3, 14, 20 * DEG)
    assert s.xy == pytest.approx(sq(10 / 14)) and s.z == pytest.approx(s.xy * 2 / (20 * DEG))
    t = B.star_tracker_sigma(20, 0.2)
    assert (t.xy, t.z) == pytest.approx((0.5, 5.0))
    assert B.combine([(2, B.Sigma(1, 2)), (1, None), (3, B.Sigma.one(1))]) == \
        pytest.approx(B.Sigma(sq(5), sq(11)))
    assert B.combine([(1, None)]) is None


def _model(b, rid, v):
    return B.evaluate(b, v, "model")[rid]


def test_model_baseline_follows_links(paper):
    lo = B.evaluate(paper, "low", "model")
    # mount frame from tolerances with k = sqrt(3), the mount chain from it
    m = lo["mount_frame"]
    assert m.xy == pytest.approx(5e-5 / B.ARCSEC / sq(3))
    i = lo["internal_frame"]
    t6 = 3 * sq(6)
    assert lo["mount_from_int"].xy == pytest.approx(sq(i.xy**2 + 2 * m.xy**2 + 2 * t6**2))
    assert lo["via_cube"].z == pytest.approx(sq(i.z**2 + t6**2 + 3**2 * 12))


def test_what_if_points_propagates(paper):
    b = B.apply_overrides(paper, ["points=26"])
    for v in paper.variants:
        base, new = B.evaluate(paper, v, "model"), B.evaluate(b, v, "model")
        k = sq(14 / 26)
        assert new["internal_frame"].xy == pytest.approx(base["internal_frame"].xy * k)
        assert new["internal_frame"].z == pytest.approx(base["internal_frame"].z * k)
        for rid in ("cube_from_int", "mount_from_int", "via_cube", "via_mount"):
            assert new[rid].z < base[rid].z
        assert new["transition6"] == base["transition6"]
        assert new["via_internal"] == base["via_internal"]
    # the paper check never moves
    assert [r.computed for r in B.budget_rows(b)] == [r.computed for r in B.budget_rows(paper)]


def test_what_if_theodolite_and_components(paper):
    b = B.apply_overrides(paper, ["theodolite=2"])
    assert _model(b, "transition6", "low").xy == pytest.approx(2 * sq(6))
    assert _model(b, "transition12", "high").z == pytest.approx(2 * sq(12))
    assert _model(b, "internal_frame", "low").xy == pytest.approx(sq(1 + 4) / sq(14))
    assert _model(b, "via_cube", "low").xy == pytest.approx(
        sq(5 / 14 + 4 * 6 + 4 * 12))
    b2 = B.apply_overrides(paper, ["theodolite.circle=1"])
    assert _model(b2, "theodolite", "low").xy == pytest.approx(sq(6))
    b3 = B.apply_overrides(paper, ["transition6.theodolite.n=24"])
    assert _model(b3, "transition6", "low").xy == pytest.approx(3 * sq(24))
    b4 = B.apply_overrides(paper, ["mount_frame=5/20"])
    assert _model(b4, "body_from_mount", "low").z == pytest.approx(sq(2 * 400 + 108 + 54))


def test_what_if_params(paper):
    b = B.apply_overrides(paper, ["fov_deg@high=20", "repeats=4", "flight_measurements=4",
                                  "resolution_arcsec=40"])
    hi = B.evaluate(b, "high", "model")
    s_star = 40 / 10
    xy = sq(s_star**2 + 9) / sq(14 * 4)
    assert hi["internal_frame"].xy == pytest.approx(xy)
    assert hi["internal_frame"].z == pytest.approx(xy * _fov(20))
    assert hi["star_tracker"].xy == pytest.approx(1.0)
    assert hi["via_internal"].xy == pytest.approx(sq(2) * 1.0 / 2)
    assert B.evaluate(b, "low", "model")["star_tracker"].z == pytest.approx(1.0 * _fov(20))


def test_exact_roll_what_if(paper):
    b = B.apply_overrides(paper, ["exact_roll=1"])
    sp = sq(1 + 9) * B.ARCSEC
    sig = B.vector_lsq_sigmas(B.cross_directions(14, 1.0), sp) / B.ARCSEC
    i = _model(b, "internal_frame", "low")
    assert i.z == pytest.approx(sig[2]) and i.z > 4 * _model(paper, "internal_frame", "low").z


@pytest.mark.parametrize("bad,words", [
    (["nope=1"], "neither a parameter"),
    (["points=abc"], "must be a number"),
    (["theodolite=x/y"], "cannot read"),
    (["theodolite.zzz=1"], "no component 'zzz'"),
    (["theodolite=1@low"], "cannot read"),
    (["theodolite@low=1"], "parameters only"),
    (["points"], "PATH=VALUE"),
])
def test_what_if_errors(paper, bad, words):
    with pytest.raises(B.BudgetError, match=words):
        B.apply_overrides(paper, bad)


def _doc():
    return json.loads(B.paper_tables_path().read_text())


def _mutate(fn):
    d = _doc()
    fn(d)
    return d


def _comp(d, rid, cid):
    r = next(r for r in d["results"] if r["id"] == rid)
    return next(c for c in r["components"] if c["id"] == cid)


@pytest.mark.parametrize("mutation,words", [
    (lambda d: _comp(d, "via_cube", "body_from_cube").update(ref="ghost"),
     "result 'via_cube' component 'body_from_cube': ref 'ghost'"),
    (lambda d: _comp(d, "theodolite", "circle").update(sigma="2 arcsec"),
     "result 'theodolite' component 'circle' sigma"),
    (lambda d: _comp(d, "theodolite", "circle").update(sigma=-1), "non-negative"),
    (lambda d: _comp(d, "transition6", "theodolite").update(ref="via_cube"), "cycle"),
    (lambda d: d["results"].append(copy.deepcopy(d["results"][0])), "duplicate id"),
    (lambda d: d["results"][0].update(rule="magic"), "unknown rule 'magic'"),
    (lambda d: _comp(d, "star_direction", "centroid").update(
        sigma={"low": 1, "mid": 2}), "unknown variant"),
    (lambda d: _comp(d, "mount_frame", "holes")["model"].update(axes="q"), "axes"),
    (lambda d: d.update(format="other"), "not a budget document"),
])
def test_loader_errors_name_the_component(mutation, words):
    with pytest.raises(B.BudgetError, match=words.replace("[", r"\[")):
        B.budget_from_dict(_mutate(mutation))


def test_load_budget_from_file(tmp_path):
    p = tmp_path / "b.json"
    p.write_text(json.dumps(_doc()))
    assert set(B.load_budget(p).results) == set(B.paper_budget().results)
    p.write_text("{not json")
    with pytest.raises(B.BudgetError, match="not valid JSON"):
        B.load_budget(p)


# ------------------------------------------------------------------ roll rule

def test_roll_rule_holds_on_fov_edge():
    for fov in (10.0, 20.0):
        c = B.roll_check("edge", 14, fov, 3.0)
        assert c.ratio == pytest.approx(1.0, abs=0.01)
        assert c.exact_xy == pytest.approx(3 / sq(14), rel=0.01)


def test_roll_rule_fails_for_crosshair_and_disk():
    c = B.roll_check("cross", 14, 20.0, 1.0)
    # independent small-angle form: sigma_z = sigma / sqrt(sum rho_i^2), rho = 0, +-1, +-2, +-3
    # deg on each of two arms
    rho2 = 2 * 2 * sum((k * DEG) ** 2 for k in (1, 2, 3))
    assert c.exact_z == pytest.approx(1 / sq(rho2), rel=2e-3)
    assert c.ratio == pytest.approx(5.0, rel=0.01)
    assert B.roll_check("cross", 26, 20.0).ratio == pytest.approx(2.67, rel=0.01)
    # uniform over the disk: mean rho^2 = R^2/2, so sqrt(2) above the rule
    assert B.roll_check("disk", 200, 20.0).ratio == pytest.approx(sq(2), rel=0.01)


def test_cross_layout():
    d = B.cross_directions(14, 1.0)
    assert d.shape == (14, 3)
    ang = sorted(round(math.degrees(math.atan2(v[0], v[2])), 9) for v in d[:7])
    assert ang == [-3, -2, -1, 0, 1, 2, 3]


def test_monte_carlo_hook_matches_information_matrix():
    dirs = B.cross_directions(14, 1.0)
    sp = 3 * B.ARCSEC
    exact = B.vector_lsq_sigmas(dirs, sp) / B.ARCSEC
    pred = B.Sigma(exact[0], exact[2])
    mc = budget_mc.monte_carlo_internal_frame(budget_mc.simulate_vector_lsq(dirs, sp), 600, seed=3,
                                      predicted=pred)
    assert mc["ratio_xy"] == pytest.approx(1.0, abs=0.12)
    assert mc["ratio_z"] == pytest.approx(1.0, abs=0.12)


SCHEMA = {"table", "item", "variant", "sigma_xy", "sigma_z", "printed_xy", "printed_z", "flag"}


def test_cli_budget_json_rows_follow_the_issue_schema(rows, run_cli):
    r = run_cli("budget", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert isinstance(out, list) and len(out) == len(rows)
    for row in out:  # every element is a table row, nothing else mixed in
        assert SCHEMA <= set(row), row
        assert row["table"] in (3, 4, 5, 6) and isinstance(row["item"], str)
        assert row["variant"] in (None, "low", "high") and isinstance(row["flag"], bool)
        ref = rows[(row["id"], row["variant"])]
        if ref.printed is None:
            assert row["printed_xy"] is None and row["printed_z"] is None
        else:
            assert (row["printed_xy"], row["printed_z"]) == (ref.printed.xy, ref.printed.z)
        if ref.computed is not None:
            assert row["sigma_xy"] == pytest.approx(ref.computed.xy, abs=1e-6)
            assert row["sigma_z"] == pytest.approx(ref.computed.z, abs=1e-6)
        assert row["flag"] is ref.flag
    by = {(x["id"], x["variant"]): x for x in out}
    # a single-valued row repeats its value in both fields
    assert by[("transition6", None)]["sigma_xy"] == by[("transition6", None)]["sigma_z"] == \
        pytest.approx(3 * sq(6), abs=1e-6)
    assert by[("body_from_cube", None)]["printed_z"] == 11
    # a range end is named by its variant
    assert by[("via_cube", "high")]["printed_z"] == 38
    assert by[("via_cube", "low")]["printed_z"] == 15
    assert sum(x["flag"] for x in out) == sum(v[4] for v in EXPECTED.values())
    # the roll-rule check rides on the internal-frame rows, for that variant's FOV
    rc = {c["layout"]: c for c in by[("internal_frame", "high")]["roll_check"]}
    assert rc["cross"]["fov_deg"] == 10 and rc["edge"]["exact_over_rule_z"] == \
        pytest.approx(1.0, abs=0.02)
    assert rc["cross"]["exact_over_rule_z"] > 2


def test_cli_budget_what_if_and_errors(run_cli):
    out2 = json.loads(run_cli("budget", "--json", "--set", "points=26").stdout)
    a = {(r["id"], r["variant"]): r for r in out2}
    assert a[("via_cube", "low")]["model_z"] < a[("via_cube", "low")]["baseline_z"]
    # the comparison with the paper never moves
    assert a[("via_cube", "low")]["sigma_z"] == pytest.approx(sq(10**2 + 11**2), abs=1e-6)
    for args, words in ((("--set", "zz=1"), "zz"), (("--monte-carlo", "1"), "at least 2"),
                        (("--file", "/nonexistent.json"), "nonexistent")):
        bad = run_cli("budget", *args)
        assert bad.returncode == 2 and words in bad.stderr and "Traceback" not in bad.stderr


def test_cli_budget_help_points_to_the_planner(run_cli):
    r = run_cli("budget", "--help")
    assert "staralign plan" in r.stdout and "virtual stand" in r.stdout
    text = run_cli("budget").stdout
    assert "staralign plan" in text and "10 of 22 printed figures flagged" in text


def test_cli_budget_monte_carlo_is_the_virtual_stand(run_cli):
    r = run_cli("budget", "--json", "--monte-carlo", "3", "--set", "points=18")
    assert r.returncode == 0, r.stderr
    out = {(x["id"], x["variant"]): x for x in json.loads(r.stdout)}
    sim = [k for k, x in out.items() if x["mc_xy"] is not None]
    assert {k[0] for k in sim} == {"internal_frame", "cube_from_int", "mount_from_int",
                                   "body_from_cube", "body_from_mount", "via_cube", "via_mount"}
    inf = out[("internal_frame", "low")]
    assert inf["mc_runs"] == 3 and inf["mc_roll_rule"]["scan"]["points_used"] == 18
    assert inf["mc_predicted_z"] > 2 * inf["model_z"]  # solver: the roll rule is optimistic
    assert out[("via_mount", "low")]["mc_nees"] > 0
    assert SCHEMA <= set(inf) and inf["table"] == 5
    txt = run_cli("budget", "--monte-carlo", "2").stdout
    assert "Monte Carlo on the virtual stand" in txt and "ring on the FOV edge" in txt
