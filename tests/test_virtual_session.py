"""The in-process virtual stand as a StandSession: built from the shipped virtual stand profile,
devices by id or role, the equipment record of the profile's devices, a session stored and
re-read through it."""
from __future__ import annotations

import dataclasses
import json

import pytest
from staralign.core import stand
from staralign.core.runner import ScanRunner
from staralign.core.session import Equipment, StandSession
from staralign.core.store import open_store
from staralign.sim import virtual as vs


@pytest.fixture(scope="module")
def direct():
    s = vs.VirtualStandSession.build(vs.simulated_params(seed=5, points=6, delay=0),
                                     serial=False)
    s.connect()
    yield s
    s.close()
    s.close()  # safe twice


def test_it_is_a_stand_session_of_the_shipped_virtual_profile(direct):
    assert isinstance(direct, StandSession)
    shipped = stand.load(stand.virtual_stand_path())
    assert direct.profile == shipped
    assert {t.id for t in shipped.theodolites} == set(direct.theodolites)
    assert [i.id for i in shipped.instruments] == [direct.tracker.iid]


def test_devices_by_id_and_by_role(direct):
    prof = direct.profile
    assert direct.device(prof.projection) is direct.theodolites[prof.projection]
    assert direct.device("projection") is direct.device(prof.projection)
    assert direct.device("reference") is direct.theodolites[prof.reference]
    assert direct.device(prof.instruments[0].id) is direct.tracker
    with pytest.raises(KeyError, match="no-such-device"):
        direct.device("no-such-device")


def test_equipment_is_the_profiles_devices(direct):
    prof = direct.profile
    eq = direct.equipment()
    assert all(isinstance(e, Equipment) for e in eq)
    assert [e.id for e in eq] == [d.id for d in prof.devices()]
    for e in eq:
        entry = prof.device(e.id)
        assert (e.plugin, e.serial, e.role) == (entry.plugin, entry.serial,
                                                 prof.role_of(e.id))
        assert e.kind == ("theodolite" if e.id in direct.theodolites else "star_tracker")
        assert e.identity["serial"] == entry.serial and e.identity["model"] == e.model
        assert e.verification_due == (entry.verification_due
                                      or vs.VIRTUAL_VERIFICATION_DUE)
    assert prof.role_of(prof.projection) in {e.role for e in eq}


def test_serial_equipment_names_the_served_instruments():
    s = vs.VirtualStandSession.build(vs.simulated_params(seed=5, points=6, delay=0))
    try:
        prof = s.profile
        eq = {e.id: e for e in s.equipment()}
        assert set(eq) == {d.id for d in prof.devices()}
        assert "GeoCOM" in eq[prof.projection].model
        assert "STL/1" in eq[prof.instruments[0].id].model
        assert s.device("projection") is not s.theodolites[prof.projection]  # the driver
        assert s.faults("T1") is None and s.faults(prof.projection) is not None
    finally:
        s.close()


def test_a_profile_that_is_not_the_virtual_stand_is_refused():
    prof = vs.virtual_profile()
    other = dataclasses.replace(prof, roles={**prof.roles, "projection": prof.reference})
    with pytest.raises(ValueError, match="projection theodolite"):
        vs.VirtualStandSession.build(vs.simulated_params(seed=0, points=6, delay=0),
                                     serial=False, profile=other)
    fewer = dataclasses.replace(prof, theodolites=prof.theodolites[:2],
                                roles={"projection": prof.theodolites[1].id})
    with pytest.raises(ValueError, match="theodolites"):
        vs.VirtualStandSession.build(vs.simulated_params(seed=0, points=6, delay=0),
                                     serial=False, profile=fewer)


def test_a_whole_session_is_stored_with_its_equipment(tmp_path, direct):
    st = open_store(tmp_path / "v.sqlite")
    try:
        eq = direct.equipment()
        inst = [(e.id, st.upsert_instrument(e.kind, e.model, e.serial,
                                            verification_due=e.verification_due or None))
                for e in eq]
        sid = st.create_session(operator="o", stand=direct.layout.meta["stand"],
                                operation=vs.SIM_OPERATION, setup=direct.setup,
                                params=direct.params, planned_steps=direct.procedure.total,
                                instruments=inst)
        out = ScanRunner(st, sid, direct.procedure, direct.measure).run()
        assert out.status == "complete" and out.done == direct.procedure.total
        got = {(i.role, i.serial) for i in st.instruments(sid)}
        assert got == {(e.id, e.serial) for e in eq}
        # the stored readings are the session's own: measuring a step again reproduces them
        obs = st.observations(sid)
        again = {s.index: direct.measure(s) for s in direct.procedure.steps([])}
        assert all(json.dumps(o.data, sort_keys=True) ==
                   json.dumps({**again[o.step], "type": o.type}, sort_keys=True) for o in obs)
    finally:
        st.close()
