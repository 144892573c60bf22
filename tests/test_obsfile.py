"""Observation file v1: round trips, defaults, and errors naming entry and field."""
import copy
import json

import pytest
from staralign.core import obsfile
from staralign.core.obsfile import ObservationFileError

DOC = {
    "format": "staralign.observations",
    "version": 1,
    "meta": {"stand": "bench 2", "operator": "A. N.", "started": "2026-12-14T10:00:00Z"},
    "reference": "T1",
    "theodolites": [{"id": "T1", "sigma_arcsec": 3.0}, {"id": "T2", "sigma_arcsec": 2.5},
                    {"id": "T3", "sigma_arcsec": 3.0, "serial": "TH-0042"}],
    "frames": [
        {"id": "st1.internal", "kind": "internal"},
        {"id": "st1.cube", "kind": "cube",
         "faces": {"+X": [1, 0, 0], "+Y": [0, 1, 0], "-Z": [0, 0, -1]}},
        {"id": "bracket.cube", "kind": "cube"},
        {"id": "st1.mount", "kind": "mount", "faces": {"+Z": [0, 0, 1], "ruler": [0, 1, 0]}},
    ],
    "instruments": [{"id": "st1", "kind": "star_tracker", "frame": "st1.internal",
                     "sigma_arcsec": 1.0, "fov_deg": 20.0, "resolution_arcsec": 10.0,
                     "vendor": {"fw": "3.1"}}],
    "observations": [
        {"type": "autocollimation", "theodolite": "T1", "frame": "st1.cube", "face": "+X",
         "hz_deg": 12.345678, "v_deg": 90.001234, "circle": "I"},
        {"type": "autocollimation", "theodolite": "T2", "frame": "bracket.cube", "face": "-Y",
         "hz_deg": 1.0, "v_deg": 270.0, "circle": "II", "repeat": 2, "note": "windy"},
        {"type": "sighting", "theodolite": "T1", "target": "T2",
         "hz_deg": 101.0, "v_deg": 90.0, "circle": "I"},
        {"type": "star", "theodolite": "T3", "instrument": "st1", "point": 0,
         "hz_deg": 200.0, "v_deg": 89.5, "circle": "I", "vector": [0.001, -0.002, 0.999997]},
    ],
    "truth": {"frames": {"st1.cube": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}, "seed": 7},
    "vendor_block": [1, 2, 3],
}


def problems_of(doc):
    with pytest.raises(ObservationFileError) as ei:
        obsfile.from_dict(doc)
    return ei.value.problems


def test_load_typed_model_and_defaults():
    s = obsfile.loads(json.dumps(DOC))
    assert s.reference_id == "T1"
    assert s.theodolite("T2").sigma_arcsec == 2.5
    assert s.theodolite("T3").extra == {"serial": "TH-0042"}
    cube = s.frame("st1.cube")
    # missing cube faces default to ideal, given ones kept as calibrated
    assert cube.normal("-X") == (-1.0, 0.0, 0.0)
    assert cube.normal("+X") == (1.0, 0.0, 0.0)
    assert set(s.frame("bracket.cube").face_normals()) == {"+X", "-X", "+Y", "-Y", "+Z", "-Z"}
    # a mount has only the mirrors it lists
    assert set(s.frame("st1.mount").face_normals()) == {"+Z", "ruler"}
    o = s.observations[1]
    assert (o.circle, o.repeat, o.extra) == ("II", 2, {"note": "windy"})
    assert s.observations[3].vector == (0.001, -0.002, 0.999997)
    assert s.truth["seed"] == 7


def test_round_trip_lossless(tmp_path):
    s = obsfile.loads(json.dumps(DOC))
    p = tmp_path / "x.json"
    obsfile.dump(s, p)
    s2 = obsfile.load(p)
    assert s2 == s
    back = json.loads(p.read_text())
    assert back["truth"] == DOC["truth"] and back["vendor_block"] == [1, 2, 3]
    assert back["instruments"][0]["vendor"] == {"fw": "3.1"}
    assert back["observations"][1]["note"] == "windy"
    # defaults are not materialised: the bracket cube has no faces written
    assert "faces" not in back["frames"][2]
    assert obsfile.dumps(s2) == obsfile.dumps(s)


def test_float_precision_survives():
    d = copy.deepcopy(DOC)
    d["observations"][0]["hz_deg"] = 12.345678901234567
    s = obsfile.loads(obsfile.dumps(obsfile.from_dict(d)))
    assert s.observations[0].hz_deg == 12.345678901234567


@pytest.mark.parametrize("mutate,expected", [
    (lambda d: d["observations"][0].update(face="+W"),
     "observations[0].face: frame 'st1.cube' has no face '+W'"),
    (lambda d: d["observations"][0].update(theodolite="T9"),
     "observations[0].theodolite: unknown theodolite 'T9'"),
    (lambda d: d["observations"][3].update(vector=[0.1, 0, 1]),
     "observations[3].vector: must be a unit vector"),
    (lambda d: d["frames"][1]["faces"].update({"+X": [1, 0.01, 0]}),
     "frames[1].faces['+X']: must be a unit vector"),
    (lambda d: d["observations"][2].update(hz_deg=360.0),
     "observations[2].hz_deg: 360 out of range [0, 360)"),
    (lambda d: d["observations"][2].update(v_deg=-1),
     "observations[2].v_deg: -1 out of range [0, 360)"),
    (lambda d: d["observations"][2].update(target="T1"),
     "observations[2].target: a theodolite cannot sight itself"),
    (lambda d: d["observations"][3].update(instrument="st9"),
     "observations[3].instrument: unknown instrument 'st9'"),
    (lambda d: d["observations"][0].update(frame="nope"),
     "observations[0].frame: unknown frame 'nope'"),
    (lambda d: d["observations"][0].update(face="-Y", frame="st1.mount"),
     "observations[0].face: frame 'st1.mount' has no face '-Y'"),
    (lambda d: d["observations"][1].update(circle="III"), "observations[1].circle"),
    (lambda d: d["observations"][1].pop("hz_deg"), "observations[1].hz_deg: missing"),
    (lambda d: d["observations"][3].pop("vector"), "needs 'vector' or 'pixel'"),
    (lambda d: d["observations"][3].update(vector=None, pixel=[512.0, 500.0]),
     "observations[3].pixel: instrument 'st1' has no camera model"),
    (lambda d: d["instruments"][0].update(frame="st2.internal"),
     "instruments[0].frame: unknown frame 'st2.internal'"),
    (lambda d: d["theodolites"].append({"id": "T1"}), "theodolites[3].id: duplicate"),
    (lambda d: d["theodolites"][1].update(sigma_arcsec=0), "theodolites[1].sigma_arcsec"),
    (lambda d: d.update(reference="T7"), "reference: unknown theodolite 'T7'"),
    (lambda d: d["frames"][0].update(kind="spaceship"), "frames[0].kind: unknown kind"),
    (lambda d: d["observations"][0].update(type="laser"), "observations[0].type"),
])
def test_bad_entries_named(mutate, expected):
    d = copy.deepcopy(DOC)
    mutate(d)
    probs = problems_of(d)
    assert any(expected in p for p in probs), probs


def test_all_problems_listed_at_once_and_nothing_loaded():
    d = copy.deepcopy(DOC)
    d["observations"][0]["face"] = "+W"
    d["observations"][2]["theodolite"] = "T8"
    with pytest.raises(ObservationFileError) as ei:
        obsfile.from_dict(d)
    assert len(ei.value.problems) == 2
    assert "2 problems" in str(ei.value)


@pytest.mark.parametrize("doc,expected", [
    ({**DOC, "format": "something.else"}, "format: expected 'staralign.observations'"),
    ({**DOC, "version": 2}, "version: unsupported version 2"),
    ([1, 2], "document must be a JSON object"),
])
def test_wrong_format_or_version(doc, expected):
    probs = problems_of(doc)
    assert any(expected in p for p in probs), probs


def test_bad_json_and_missing_file(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(ObservationFileError, match="not valid JSON"):
        obsfile.load(p)
    with pytest.raises(ObservationFileError, match="cannot read"):
        obsfile.load(tmp_path / "missing.json")


def test_pixel_only_accepted_with_camera_model():
    d = copy.deepcopy(DOC)
    d["instruments"][0]["camera"] = {"focal_length_mm": 50.0, "principal_point_px": [512, 512],
                                     "pixel_pitch_um": 5.5}
    d["observations"][3].pop("vector")
    d["observations"][3]["pixel"] = [512.5, 480.25]
    s = obsfile.from_dict(d)
    assert s.observations[3].pixel == (512.5, 480.25) and s.observations[3].vector is None
    assert obsfile.loads(obsfile.dumps(s)) == s


def test_bad_camera_model_named():
    d = copy.deepcopy(DOC)
    d["instruments"][0]["camera"] = {"focal_length_mm": -5.0, "principal_point_px": [512, 512],
                                     "pixel_pitch_um": 5.5}
    probs = problems_of(d)
    assert any(p.startswith("instruments[0].camera.focal_length_mm") for p in probs), probs


def test_compensator_state_checked_on_load():
    doc = copy.deepcopy(DOC)
    doc["observations"][0]["tilt_arcsec"] = [10.0, 250.0]
    doc["observations"][1]["compensator"] = "off"
    doc["observations"][2]["cross_incline_arcsec"] = "x"
    doc["observations"][3]["length_incline_arcsec"] = -245.0
    p = problems_of(doc)
    assert p[0].startswith("observations[0].tilt_arcsec: compensator out of range (250\"")
    assert p[1].startswith("observations[1].compensator: the reading was taken with the "
                           "compensator off")
    assert p[2].startswith("observations[2].cross_incline_arcsec: must be a finite number")
    assert p[3].startswith("observations[3].length_incline_arcsec: compensator out of range")
    # a theodolite with a wider compensator range accepts the tilt; in-range tilts load
    doc = copy.deepcopy(DOC)
    doc["theodolites"][0]["compensator_range_arcsec"] = 300.0
    doc["observations"][0]["tilt_arcsec"] = [10.0, 250.0]
    doc["observations"][3]["length_incline_arcsec"] = -20.0
    s = obsfile.from_dict(doc)
    assert s.observations[0].extra["tilt_arcsec"] == [10.0, 250.0]
    assert obsfile.loads(obsfile.dumps(s)) == s


def _many_t2_observations(doc, n=9):
    """``doc`` with ``n`` more sightings T2 -> T1 (each names T2)."""
    for k in range(n):
        doc["observations"].append({"type": "sighting", "theodolite": "T2", "target": "T1",
                                    "hz_deg": 10.0 + k, "v_deg": 90.0})
    return doc


@pytest.mark.parametrize("field,value,expected", [
    ("sigma_arcsec", -2.0, "theodolites[1].sigma_arcsec: must be positive, got -2"),
    ("sigma_arcsec", "3", "theodolites[1].sigma_arcsec: must be a number"),
    ("compensator_range_arcsec", 0, "theodolites[1].compensator_range_arcsec: must be positive"),
])
def test_one_bad_theodolite_field_is_one_problem(field, value, expected):
    d = _many_t2_observations(copy.deepcopy(DOC))
    d["theodolites"][1][field] = value
    d["observations"][-1]["tilt_arcsec"] = 100.0  # within the default range: not reported
    # T2 is named by its own sighting entries, by observation 1 and as the target of 2
    assert sum("T2" in (o.get("theodolite"), o.get("target")) for o in d["observations"]) > 9
    p = problems_of(d)
    assert len(p) == 1 and p[0].startswith(expected), p


def test_compensator_range_named_by_index_like_every_other_field():
    d = copy.deepcopy(DOC)
    d["theodolites"][2]["compensator_range_arcsec"] = "wide"
    p = problems_of(d)
    assert p == ["theodolites[2].compensator_range_arcsec: must be a number, got \"wide\""]


def test_a_theodolite_without_id_still_leaves_its_observations_unknown():
    # no id: nothing can be known about it, so observations naming T2 are reported
    d = copy.deepcopy(DOC)
    del d["theodolites"][1]["id"]
    p = problems_of(d)
    assert p[0] == "theodolites[1].id: missing"
    assert "observations[1].theodolite: unknown theodolite 'T2'" in p
    assert "observations[2].target: unknown theodolite 'T2'" in p


@pytest.mark.parametrize("mutate,expected", [
    (lambda d: d["frames"][1].update(kind="spaceship"), "frames[1].kind: unknown kind"),
    (lambda d: d["frames"][1]["faces"].update({"+X": [1, 0.01, 0]}),
     "frames[1].faces['+X']: must be a unit vector"),
    (lambda d: d["instruments"][0].update(sigma_arcsec=0),
     "instruments[0].sigma_arcsec: must be positive"),
    (lambda d: d["instruments"][0].update(camera={"focal_length_mm": -5.0,
                                                  "principal_point_px": [512, 512],
                                                  "pixel_pitch_um": 5.5}),
     "instruments[0].camera.focal_length_mm"),
])
def test_one_bad_frame_or_instrument_field_is_one_problem(mutate, expected):
    d = copy.deepcopy(DOC)
    d["observations"][3].pop("vector")  # the star observation is a centroid
    d["observations"][3]["pixel"] = [512.5, 480.25]
    d["instruments"][0]["camera"] = {"focal_length_mm": 50.0, "principal_point_px": [512, 512],
                                     "pixel_pitch_um": 5.5}
    obsfile.from_dict(d)  # valid as it stands
    mutate(d)
    p = problems_of(d)
    assert len(p) == 1 and p[0].startswith(expected), p
