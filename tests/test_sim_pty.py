"""Simulated instruments over a pseudo-terminal: the whole driver stack through a real tty.

The simulators serve GeoCOM and STL/1 on the master side of ``os.openpty()``; the drivers open
the slave (``/dev/pts/N``) as an ordinary serial port through pyserial.
"""
import json
import math
import os
import subprocess
import sys
import termios
import time

import numpy as np
import pytest
import serial
from staralign.core import devices as dv
from staralign.core.rotations import ARCSEC
from staralign.plugins.leica_geocom.driver import LeicaGeoCOMTheodolite
from staralign.plugins.serial_star_tracker import protocol as stl
from staralign.plugins.serial_star_tracker.driver import SerialStarTracker
from staralign.plugins.sim_devices.servers import PtyServer, start_sim_devices
from staralign.sim.stand import SimStand, expected_star_vector

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty") or sys.platform == "win32",
                                reason="pseudo-terminals need POSIX")


@pytest.fixture
def sims():
    s = start_sim_devices(SimStand.misaligned((40.0, -25.0, 60.0)), transport="pty")
    yield s
    s.stop()


def test_pty_is_a_raw_serial_device(sims):
    path = sims.theodolite.url
    assert path != sims.star_tracker.url and os.path.exists(path)
    assert os.isatty(fd := os.open(path, os.O_RDWR | os.O_NOCTTY))
    try:
        lflag = termios.tcgetattr(fd)[3]
        assert lflag & (termios.ECHO | termios.ICANON | termios.ISIG) == 0  # tty.setraw
    finally:
        os.close(fd)
    # plain pyserial on the device path, bytes exactly as on the wire (no CR/LF translation)
    with serial.Serial(path, 19200, timeout=2) as ser:
        ser.write(b"%R1Q,5003,41:\r\n")
        assert ser.read_until(b"\n") == b"%R1P,0,41:0,123456\r\n"
    with serial.Serial(sims.star_tracker.url, timeout=2) as ser:
        ser.write(stl.frame("ID,9"))
        assert stl.unframe(ser.read_until(b"\n")) == "ID,9,StarAlign,SIM-ST,ST-0001,1.0"


def test_geocom_driver_over_pty(sims):
    th = LeicaGeoCOMTheodolite(port=sims.theodolite.url, timeout_s=1.0)
    th.connect()
    try:
        ident = th.identity()
        assert (ident.model, ident.serial) == ("TS30 SIM", "123456")
        th.position(dv.PositionTo(math.radians(12.25), math.radians(84.5)))
        r = th.read_angles()
        assert r.hz_deg == pytest.approx(12.25, abs=1e-9)
        assert r.v_deg == pytest.approx(84.5, abs=1e-9)
        assert r.circle == "I" and r.compensator_on is True
        assert r.cross_incline == pytest.approx(2.0 * ARCSEC)
        th.change_face()
        r2 = th.read_angles()  # the same line of sight on circle II
        assert r2.circle == "II"
        assert r2.hz_deg == pytest.approx(192.25, abs=1e-9)
        assert r2.v_deg == pytest.approx(360.0 - 84.5, abs=1e-9)
    finally:
        th.close()


def test_star_tracker_over_pty_sees_the_projected_star(sims):
    th = LeicaGeoCOMTheodolite(port=sims.theodolite.url, timeout_s=1.0)
    st = SerialStarTracker(port=sims.star_tracker.url, timeout_s=1.0)
    th.connect()
    st.connect()
    try:
        assert st.identity().model == "SIM-ST"
        for dhz, dv_ in [(0, 0), (1.5, -0.5), (-2, 1)]:
            th.position(dv.PositionTo(math.radians(dhz % 360), math.radians(90 + dv_)))
            r = th.read_angles()
            u = expected_star_vector(sims.stand.m_int_from_t, r.hz_deg, r.v_deg, r.circle)
            for mode in ("centroids", "vectors"):
                f = st.read_stars(dv.ReadStars(mode))
                assert len(f.stars) == 1
                ang = math.acos(min(1.0, float(np.dot(u, f.stars[0].vector))))
                assert ang < 0.01 * ARCSEC
        assert not st.read_attitude().valid
    finally:
        th.close()
        st.close()


def test_faults_over_pty_driver_recovers(sims):
    th = LeicaGeoCOMTheodolite(port=sims.theodolite.url, timeout_s=0.5)
    th.connect()
    f = sims.theodolite.faults
    try:
        f.drop()
        with pytest.raises(dv.DeviceTimeout, match="no reply"):
            th.read_angles(dv.ReadAngles(timeout_s=0.2))
        assert th.read_angles().circle == "I"
        f.garbage()
        with pytest.raises(dv.DeviceProtocolError, match="garbled"):
            th.read_angles(dv.ReadAngles(timeout_s=0.2))
        f.noise()
        assert th.read_angles().v_deg == pytest.approx(90.0)
        # a late reply stays in the tty buffer and must not be taken for the next request
        th.position(dv.PositionTo(math.radians(5.0), math.radians(80.0)))
        f.delay(0.4)
        t0 = time.monotonic()
        with pytest.raises(dv.DeviceTimeout):
            th.compensator_on(0.15)
        assert time.monotonic() - t0 < 0.4
        r = th.read_angles()  # the late reply arrives while we wait for this one: dropped
        assert r.hz_deg == pytest.approx(5.0, abs=1e-9)
        assert th.client.stale_replies == 1
        f.delay(0.3)
        with pytest.raises(dv.DeviceTimeout):
            th.compensator_on(0.1)
        time.sleep(0.35)  # the late reply is in the tty buffer now: flushed before the next
        assert th.read_angles().v_deg == pytest.approx(80.0, abs=1e-9)
        assert th.client.stale_replies == 1
        f.none().code(1290)
        with pytest.raises(dv.InstrumentError, match="1290"):
            th.read_angles()
        f.none().code(1288)
        assert th.read_angles().warnings[0].code == 1288
    finally:
        th.close()


def test_disconnect_closes_master_and_driver_reports_it(sims):
    server = sims.theodolite
    old = server.url
    th = LeicaGeoCOMTheodolite(port=old, timeout_s=1.0)
    th.connect()
    server.faults.none().disconnect()  # incline switch answered, then the cable goes
    t0 = time.monotonic()
    with pytest.raises(dv.DeviceDisconnected):
        th.read_angles()
    assert time.monotonic() - t0 < 0.9  # reported at once, not as a timeout
    th.close()
    assert server.disconnects == 1
    new = server.url  # the adapter came back (the kernel may reuse the pts number)
    assert os.path.exists(new)
    th = LeicaGeoCOMTheodolite(port=new, timeout_s=1.0)
    th.connect()
    assert th.read_angles().circle == "I"
    th.close()
    # the star tracker, too: its next exchange fails cleanly
    st = SerialStarTracker(port=sims.star_tracker.url, timeout_s=1.0)
    st.connect()
    sims.star_tracker.faults.disconnect()
    with pytest.raises(dv.DeviceDisconnected):
        st.read_stars()
    st.close()


def test_no_reopen_leaves_the_port_dead():
    from staralign.plugins.sim_devices.servers import GeoComSim

    with PtyServer(GeoComSim(SimStand()), reopen=False) as server:
        th = LeicaGeoCOMTheodolite(port=server.url, timeout_s=0.5)
        th.connect()
        server.faults.disconnect()
        with pytest.raises(dv.DeviceDisconnected):
            th.connect()
        th.close()
        th = LeicaGeoCOMTheodolite(port=server.url, timeout_s=0.3)
        with pytest.raises(dv.DeviceError):  # the port is gone (cannot open) or dead
            th.connect()
        th.close()


@pytest.mark.parametrize("transport", ["pty", "socket"])
def test_close_from_another_thread_aborts_a_pending_read(transport):
    """docs/plugins.md, threading rules: close() aborts a read cleanly (a typed error)."""
    import threading

    with start_sim_devices(transport=transport) as s:
        th = LeicaGeoCOMTheodolite(port=s.theodolite.url, timeout_s=3.0)
        st = SerialStarTracker(port=s.star_tracker.url, timeout_s=3.0)
        th.connect()
        st.connect()
        s.theodolite.faults.delay(2.0)
        s.star_tracker.faults.delay(2.0)
        got = {}

        def read(name, fn):
            t0 = time.monotonic()
            try:
                fn()
                got[name] = ("returned", 0.0)
            except Exception as exc:  # the type is what is tested
                got[name] = (exc, time.monotonic() - t0)

        workers = [threading.Thread(target=read, args=("th", th.read_angles)),
                   threading.Thread(target=read, args=("st", st.read_stars))]
        for w in workers:
            w.start()
        time.sleep(0.2)
        th.close()
        st.close()
        for w in workers:
            w.join(5)
        for name in ("th", "st"):
            exc, dt = got[name]
            assert isinstance(exc, dv.DeviceDisconnected), (name, exc)
            assert "closed while" in str(exc) and dt < 1.0


# --------------------------------------------------------------------------- CLI

def test_cli_device_read_over_pty(sims, run_cli):
    sims.stand.point(3.5, 88.25)
    out = run_cli("device", "read", "leica-geocom", "--port", sims.theodolite.url,
                  "--timeout", "1", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["port"] == sims.theodolite.url
    assert doc["hz_deg"] == pytest.approx(3.5, abs=1e-9)
    assert doc["v_deg"] == pytest.approx(88.25, abs=1e-9)
    assert doc["circle"] == "I" and doc["warning"] is None

    out = run_cli("device", "read", "serial-star-tracker", "--port", sims.star_tracker.url,
                  "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    u = expected_star_vector(sims.stand.m_int_from_t, 3.5, 88.25, "I")
    assert len(doc["stars"]) == 1 and doc["stars"][0]["vector"] == pytest.approx(u, abs=1e-9)

    sims.theodolite.faults.drop(10)
    out = run_cli("device", "read", "leica-geocom", "--port", sims.theodolite.url,
                  "--timeout", "0.3")
    assert out.returncode == 3 and "no reply" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr


def test_cli_simulate_devices_pty_serves_real_serial_ports():
    import signal

    # SIGINT default in the child even when this runs as a background job (which ignores it)
    p = subprocess.Popen([sys.executable, "-m", "staralign.app", "simulate", "devices", "--pty",
                          "--json", "--seconds", "60"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        doc = json.loads(p.stdout.readline())
        assert doc["transport"] == "pty"
        th_port, st_port = doc["theodolite"]["url"], doc["star_tracker"]["url"]
        assert th_port.startswith("/dev/") and os.isatty(fd := os.open(th_port, os.O_RDWR))
        os.close(fd)
        th = LeicaGeoCOMTheodolite(th_port, timeout_s=5.0)
        st = SerialStarTracker(st_port, timeout_s=5.0)
        th.connect()
        st.connect()
        th.position(dv.PositionTo(math.radians(1.0), math.radians(90.5)))
        r = th.read_angles()
        u = st.read_stars(dv.ReadStars("vectors")).stars[0].vector
        th.close()
        st.close()
        assert r.hz_deg == pytest.approx(1.0, abs=1e-9) and r.circle == "I"
        m = SimStand().m_int_from_t  # the nominal stand of the command
        assert np.allclose(u, expected_star_vector(m, 1.0, 90.5), atol=1e-8)
    finally:
        p.send_signal(signal.SIGINT)
        rc = p.wait(timeout=20)
    assert rc == 0, p.stderr.read()


def test_cli_simulate_devices_reports_a_renamed_pty(monkeypatch, capsys):
    """After a simulated unplug the kernel may give the re-opened pty another name: the
    command prints the new one."""
    import argparse
    import threading

    from staralign.app.commands import simulate_devices as cmd
    from staralign.plugins.sim_devices import servers

    started = []
    real = servers.start_sim_devices

    def spy(*a, **kw):
        started.append(real(*a, **kw))
        return started[-1]

    monkeypatch.setattr(servers, "start_sim_devices", spy)
    parser = argparse.ArgumentParser()
    cmd.register(parser.add_subparsers())
    args = parser.parse_args(["devices", "--pty", "--seconds", "1.5"])
    t = threading.Thread(target=lambda: started.append(args.func(args)))
    t.start()
    while not started:
        time.sleep(0.02)
    sims = started[0]
    old = sims.theodolite.url
    keep = os.open(old, os.O_RDWR | os.O_NOCTTY)  # holds the old number: the new pair differs
    try:
        th = LeicaGeoCOMTheodolite(old, timeout_s=1.0)
        th.connect()
        sims.theodolite.faults.disconnect()
        with pytest.raises(dv.DeviceDisconnected):
            th.read_angles()
        th.close()
        new = sims.theodolite.url
        t.join(10)
    finally:
        os.close(keep)
    assert started[-1] == 0 and new != old
    out = capsys.readouterr().out
    assert old in out and f"theodolite port is now {new}" in out
