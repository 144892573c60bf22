"""Tests of the Example theodolite plugin: no hardware, no installation needed.

* ``expected_protocol``: the driver against command/reply transcripts (exact bytes).
* ``assert_plugin_conforms``: the package's manifest read as StarAlign's discovery reads it
  (every contribution validated), the factory imported, and a (scripted) device checked
  against the Theodolite protocol.
"""
import math

import pytest
from example_theodolite.driver import ExampleTheodolite
from staralign.core import devices as dv
from staralign.plugins.testing import assert_plugin_conforms, expected_protocol

PACKAGE, PLUGIN_ID = "example_theodolite", "example-theodolite"
HELLO = (b"ID?\r\n", b"ID,Example,ET-1,0042,1.0\r\n")


def test_manifest_and_factory_conform():
    assert_plugin_conforms(PACKAGE, PLUGIN_ID)


def test_device_conforms_to_the_theodolite_protocol():
    script = [HELLO, (b"ANG?\r\n", b"ANG,12.5,87.25,1,1\r\n")]
    with expected_protocol(ExampleTheodolite, script, connect=True) as dev:
        assert_plugin_conforms(PACKAGE, PLUGIN_ID, device=dev)


def test_identity_and_readings():
    script = [HELLO, (b"ID?\r\n", b"ID,Example,ET-1,0042,1.0\r\n"),
              (b"ANG?\r\n", b"ANG,12.5,87.25,1,1\r\n"),
              (b"ANG?\r\n", b"ANG,192.5,272.75,2,0\r\n")]
    with expected_protocol(ExampleTheodolite, script, connect=True) as dev:
        ident = dev.identity()
        r1 = dev.read_angles()
        r2 = dev.read_angles(dv.ReadAngles(timeout_s=0.5))
    assert (ident.model, ident.serial, ident.firmware) == ("ET-1", "0042", "1.0")
    assert r1.hz == pytest.approx(math.radians(12.5)) and r1.v_deg == pytest.approx(87.25)
    assert r1.circle == "I" and r1.compensator_on is True
    assert r2.circle == "II" and r2.compensator_on is False
    assert r2.hz_deg == pytest.approx(192.5)


@pytest.mark.parametrize("reply,exc,text", [
    (b"ERR,3,not levelled\r\n", dv.InstrumentError, "3 EXA_ERROR: not levelled"),
    (b"ANG,12.5,87.25\r\n", dv.DeviceProtocolError, "unexpected reply"),
    (b"ANG,x,87.25,1,1\r\n", dv.DeviceProtocolError, "not numbers"),
    (b"ANG,12.5,87.25,3,1\r\n", dv.DeviceProtocolError, "face"),
    (b"ANG,400,87.25,1,1\r\n", dv.DeviceProtocolError, "out of range"),
    (None, dv.DeviceTimeout, "silent"),  # the instrument does not answer
])
def test_errors_are_typed(reply, exc, text):
    with pytest.raises(exc, match=text):
        with expected_protocol(ExampleTheodolite, [HELLO, (b"ANG?\r\n", reply)],
                               connect=True) as dev:
            dev.read_angles(dv.ReadAngles(timeout_s=0.1))


def test_input_is_flushed_after_a_timeout():
    script = [(b"ANG?\r\n", None), (b"ANG?\r\n", b"ANG,1,2,1,1\r\n")]
    with expected_protocol(ExampleTheodolite, script) as dev:
        with pytest.raises(dv.DeviceTimeout):
            dev.read_angles(dv.ReadAngles(timeout_s=0.05))
        assert dev.read_angles().hz_deg == pytest.approx(1.0)
        assert dev._transport.resets == 1  # the late-reply guard ran before the 2nd request
