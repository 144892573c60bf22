"""`staralign plugins new`: the plugin template generates complete, conforming vendor packages."""
import importlib.metadata as md
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from cli_helpers import capture_cli
from staralign.app.commands import plugins as cmd
from staralign.core import devices as dv
from staralign.core import pluginapi as pa
from staralign.core.rotations import ARCSEC, rotvec_to_matrix
from staralign.plugins import testing as kit


def spawn_cli(*args, env=None, cwd=None):
    """``staralign ARGS`` in a new process (for another set of installed distributions)."""
    return subprocess.run([sys.executable, "-m", "staralign.app", *args], capture_output=True,
                          text=True, timeout=60, env=env, cwd=cwd)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Both kinds generated once through the CLI (shared by the tests of this module)."""
    out = tmp_path_factory.mktemp("gen")
    for name, kind in (("Acme DT5", "device"), ("acme-mean", "operation")):
        r = capture_cli("plugins", "new", name, "--kind", kind, "--out", str(out))
        assert r.returncode == 0, r.stderr
        assert "created" in r.stdout
    return out


@pytest.fixture
def on_path(monkeypatch, generated):
    for d in ("acme-dt5", "acme-mean"):
        monkeypatch.syspath_prepend(str(generated / d / "src"))
    yield generated
    for m in [m for m in sys.modules if m.split(".")[0] in ("acme_dt5", "acme_mean")]:
        del sys.modules[m]


def test_names_are_derived_and_checked():
    n = cmd.plugin_names("Acme DT5")
    assert n == {"id": "acme-dt5", "module": "acme_dt5", "cls": "AcmeDt5",
                 "display": "Acme DT5", "dist": "staralign-acme-dt5"}
    assert cmd.plugin_names("acme_dt5")["id"] == "acme-dt5"
    for bad in ("", "5x", "--", "acme/dt5", "ünï", "class"):
        with pytest.raises(cmd.TemplateError):
            cmd.plugin_names(bad)
    with pytest.raises(cmd.TemplateError, match="display name"):
        cmd.plugin_names("acme", 'say "hi"')


def test_refuses_shadowing_names_and_non_empty_targets(tmp_path, generated, run_cli):
    with pytest.raises(cmd.TemplateError, match="already importable"):
        cmd.new_plugin_package("json", "device", tmp_path)  # would shadow the stdlib
    r = run_cli("plugins", "new", "Acme DT5", "--out", str(generated))
    assert r.returncode == 2 and "not empty" in r.stderr and "Traceback" not in r.stderr
    with pytest.raises(cmd.TemplateError, match="kind"):
        cmd.new_plugin_package("acme", "gadget", tmp_path)


def test_generated_files_are_renamed_throughout(generated):
    root = generated / "acme-dt5"
    files = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())
    assert files == ["README.md", "pyproject.toml", "src/acme_dt5/__init__.py",
                     "src/acme_dt5/driver.py", "src/acme_dt5/plugin.json",
                     "tests/test_acme_dt5.py"]
    for p in list(root.rglob("*")) + list((generated / "acme-mean").rglob("*")):
        if p.is_file():
            text = p.read_text()
            assert "example_" not in text and "example-" not in text, p
            assert "ExampleTheodolite" not in text and "ExampleOperation" not in text, p
    doc = json.loads((root / "src" / "acme_dt5" / "plugin.json").read_text())
    assert doc["name"] == "staralign-acme-dt5"  # one manifest for the distribution
    (man,) = doc["contributions"]
    assert man["id"] == "acme-dt5" and man["factory"] == "acme_dt5.driver:AcmeDt5"
    assert man["display_name"] == "Acme DT5"
    pyproject = (root / "pyproject.toml").read_text()
    entry_points = pyproject.split('[project.entry-points."staralign.plugins"]')[1]
    entry_points = [ln for ln in entry_points.split("[")[0].splitlines()
                    if ln.strip() and not ln.startswith("#")]
    assert entry_points == ['"staralign-acme-dt5" = "acme_dt5"']  # one entry point, by name
    assert 'name = "staralign-acme-dt5"' in pyproject


def test_generated_device_conforms_from_its_folder(on_path):
    assert kit.check_plugin("acme_dt5", "acme-dt5") == []
    from acme_dt5.driver import AcmeDt5

    script = [(b"ID?\r\n", b"ID,ACME,DT5,77,2.1\r\n"), (b"ANG?\r\n", b"ANG,359.5,91.5,2,1\r\n")]
    with kit.expected_protocol(AcmeDt5, script, connect=True) as dev:
        kit.assert_plugin_conforms("acme_dt5", "acme-dt5", device=dev)
    with kit.expected_protocol(AcmeDt5, [(b"ANG?\r\n", b"ANG,10,80,1,0\r\n")]) as dev:
        r = dev.read_angles(dv.ReadAngles(timeout_s=0.1))
    assert (r.hz_deg, r.v_deg, r.circle, r.compensator_on) == (10.0, 80.0, "I", False)


def test_a_second_contribution_goes_into_the_same_manifest(generated, tmp_path, monkeypatch):
    """A vendor adds a device to the generated package by listing it in the one manifest."""
    import shutil

    root = tmp_path / "acme-dt5"
    shutil.copytree(generated / "acme-dt5", root)
    path = root / "src" / "acme_dt5" / "plugin.json"
    doc = json.loads(path.read_text())
    (first,) = doc["contributions"]
    second = dict(first, id="acme-dt5-bt", display_name="Acme DT5 over Bluetooth",
                  settings=dict(first["settings"], baud={"type": "integer", "default": 115200}))
    doc["contributions"].append(second)
    path.write_text(json.dumps(doc))
    monkeypatch.syspath_prepend(str(root / "src"))
    for m in [m for m in sys.modules if m.split(".")[0] == "acme_dt5"]:
        monkeypatch.delitem(sys.modules, m)
    assert kit.check_plugin("acme_dt5") == []
    reg = pa.PluginRegistry()
    reg.discover([md.EntryPoint("staralign-acme-dt5", "acme_dt5", pa.ENTRY_POINT_GROUP)])
    assert [r.id for r in reg.records()] == ["acme-dt5", "acme-dt5-bt"]
    assert reg.get("acme-dt5-bt").manifest.validate_settings({"port": "x"})["baud"] == 115200
    assert reg.get("acme-dt5").manifest.validate_settings({"port": "x"})["baud"] == 9600
    doc["contributions"].append(dict(first))  # the same id twice: the kit says so
    path.write_text(json.dumps(doc))
    (problem,) = kit.check_plugin("acme_dt5")
    assert "acme-dt5: id listed twice" in problem


def test_generated_operation_conforms_from_its_folder(on_path):
    m = rotvec_to_matrix([0.1, 0.2, -0.3])
    ests = [m @ rotvec_to_matrix(np.array(d) * ARCSEC) for d in ((3, 0, 0), (-3, 0, 0))]
    kit.assert_plugin_conforms("acme_mean", "acme-mean", operation_inputs={"estimates": ests})
    reg = pa.PluginRegistry()
    reg.discover([md.EntryPoint("staralign-acme-mean", "acme_mean", pa.ENTRY_POINT_GROUP)])
    assert [r.id for r in reg.records()] == ["acme-mean"]
    res = reg.create("acme-mean", {"key": "cube<-int"}).run({"estimates": ests})
    assert np.allclose(res.matrices["cube<-int"], m, atol=1e-14)


@pytest.mark.slow
@pytest.mark.parametrize("pkg,n_tests", [("acme-dt5", 10), ("acme-mean", 6)])
def test_generated_package_own_tests_pass(generated, pkg, n_tests):
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "-p", "no:xvfb"], cwd=generated / pkg,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{n_tests} passed" in r.stdout


def test_conformance_kit_rejects_bad_operation_results():
    class Op:
        def __init__(self, res):
            self.res = res

        def run(self, inputs):
            return self.res

    good = np.eye(3).tolist()
    cases = [
        (pa.OperationResult({"a<-b": good}, {"a<-b": np.eye(3) * 1e-10}), None),
        ({"a<-b": good}, "not OperationResult"),
        (pa.OperationResult({"a<-b": good}), "no covariance"),
        (pa.OperationResult({"ab": good}, {"ab": np.eye(3)}), "not 'dst<-src'"),
        (pa.OperationResult({"a<-b": np.diag([1, 1, -1])}, {"a<-b": np.eye(3)}), "proper"),
        (pa.OperationResult({"a<-b": good}, {"a<-b": -np.eye(3)}), "semi-definite"),
        (pa.OperationResult({"a<-b": good}, {"a<-b": np.eye(3), "c<-d": np.eye(3)}),
         "without a matrix"),
    ]
    for res, text in cases:
        problems = kit.check_operation(Op(res), {})
        if text is None:
            assert problems == []
        else:
            assert any(text in p for p in problems), (text, problems)


@pytest.mark.slow
def test_pip_installed_packages_are_discovered_and_usable(generated, tmp_path):
    """Both generated packages, pip-installed from their folders, are found via their entry
    points; the device plugin then reads a simulated instrument over a real serial port."""
    target = tmp_path / "site"
    # build isolation fetches setuptools from the package index: bounded, skipped if offline
    try:
        kit.pip_install([generated / "acme-dt5", generated / "acme-mean"], target,
                        timeout_s=180)
    except kit.PackageIndexUnavailable as exc:
        pytest.skip(f"package index unreachable, cannot build the generated packages: {exc}")
    env = dict(os.environ, PYTHONPATH=str(target))
    out = spawn_cli("plugins", "--json", env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    doc = {p["id"]: p for p in json.loads(out.stdout)["plugins"]}
    dev, op = doc["acme-dt5"], doc["acme-mean"]
    assert dev["status"] == "loaded" and dev["distribution"] == "staralign-acme-dt5"
    assert dev["entry_point"] == "staralign-acme-dt5 = acme_dt5"
    assert op["distribution"] == "staralign-acme-mean"
    assert dev["kind"] == "device" and dev["device_type"] == "theodolite"
    assert op["status"] == "loaded" and op["kind"] == "operation"
    assert doc["leica-geocom"]["status"] == "loaded"  # the built-ins are unaffected
    if not hasattr(os, "openpty"):
        return
    from staralign.plugins.sim_devices.servers import PtyServer

    def instrument(line, fault):
        return {b"ID?": b"ID,ACME,DT5,77,2.1\r\n",
                b"ANG?": b"ANG,123.25,88.5,2,1\r\n"}.get(line, b"ERR,1,unknown\r\n")

    with PtyServer(instrument) as tty:
        out = spawn_cli("device", "read", "acme-dt5", "--port", tty.url, "--json", env=env,
                        cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    rd = json.loads(out.stdout)
    assert rd["hz_deg"] == pytest.approx(123.25, abs=1e-12)
    assert rd["v_deg"] == pytest.approx(88.5, abs=1e-12) and rd["circle"] == "II"
    assert rd["identity"]["serial"] == "77"
