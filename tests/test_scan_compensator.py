"""The compensator state of every device reading reaches the procedure's acceptance check:
a reading taken with the compensator off (or tilted past its range) is refused, not stored,
and the session resumes from that step."""
import pytest
from staralign.core import store as st
from staralign.core.procedures import ProcedureError
from staralign.core.runner import ScanRunner
from staralign.sim import virtual as vs


def _simulated(tmp_path):
    params = vs.simulated_params(seed=2, points=6, delay=0)
    sim = vs.VirtualStandSession.build(params, serial=False)
    s = st.open_store(tmp_path / "c.sqlite")
    sid = s.create_session(operator="test", stand="virtual", operation="stage1.op2a",
                           setup={}, params=params, planned_steps=sim.procedure.total)
    return sim, s, sid


def test_reading_with_compensator_off_is_refused_and_scan_resumes(tmp_path):
    sim, s, sid = _simulated(tmp_path)
    sim.connect()

    def bad_at_3(step):
        obs = sim.measure(step)
        assert obs["compensator"] is True  # the device's state travels with the reading
        if step.index == 3:
            obs["compensator"] = False
        return obs

    try:
        with pytest.raises(ProcedureError, match="compensator off"):
            ScanRunner(s, sid, sim.procedure, bad_at_3).run()
        sess = s.get_session(sid)
        assert sess.status == "interrupted" and sess.n_observations == 3
        assert sorted(o.step for o in s.observations(sid)) == [0, 1, 2]
        out = ScanRunner(s, sid, sim.procedure, sim.measure).run()
        assert out.status == "complete"
        assert sorted(o.step for o in s.observations(sid)) == list(range(sim.procedure.total))
    finally:
        sim.close()
        s.close()


def test_reading_tilted_past_the_compensator_range_is_refused(tmp_path):
    sim, s, sid = _simulated(tmp_path)
    sim.connect()

    def tilted(step):
        obs = sim.measure(step)
        obs["cross_incline_arcsec"] = 10 * 60.0  # 10', beyond the +-4' working range
        return obs

    try:
        with pytest.raises(ProcedureError, match="compensator out of range"):
            ScanRunner(s, sid, sim.procedure, tilted).run()
        assert s.get_session(sid).n_observations == 0
    finally:
        sim.close()
        s.close()
