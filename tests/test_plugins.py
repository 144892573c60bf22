"""Plugin discovery: manifests without import, lazy loading, every failure reported."""
import importlib.metadata as md
import json
import math
import os
import pathlib
import subprocess
import sys

import pytest
from staralign.core import pluginapi as pa
from staralign.plugins import testing as kit

FIXTURES = pathlib.Path(__file__).parent / "fixtures"
GROUP = pa.ENTRY_POINT_GROUP
BUILTIN = {"leica-geocom", "manual-theodolite", "serial-star-tracker", "sim-theodolite",
           "sim-star-tracker", "stage1", "stage2", "stage3"}


def ep(name, value):
    return md.EntryPoint(name, value, GROUP)


@pytest.fixture
def fakevendor(monkeypatch):
    monkeypatch.syspath_prepend(str(FIXTURES / "fakevendor"))
    for m in [m for m in sys.modules if m.startswith("fv_")]:
        monkeypatch.delitem(sys.modules, m)
    eps = [ep("fv-good", "fv_good"), ep("fv-badimport", "fv_badimport"),
           ep("fv-wrongapi", "fv_wrongapi"), ep("fv-badjson", "fv_badjson"),
           ep("fv-missing", "no_such_vendor_pkg"), ep("fv-attr", "fv_good:thing"),
           ep("fv-misnamed", "fv_good")]
    monkeypatch.setattr(pa, "_entry_points", lambda: eps)
    return eps


def test_manifests_are_read_without_importing_plugin_code(fakevendor):
    reg = pa.PluginRegistry()
    reg.discover()
    assert "fv_good" not in sys.modules and "fv_good.driver" not in sys.modules
    good = reg.get("fv-good")
    assert good.status == "discovered" and good.manifest.version == "0.3.1"
    factory = reg.load("fv-good")
    assert "fv_good.driver" in sys.modules and good.status == "loaded"
    assert reg.load("fv-good") is factory  # imported once


def test_every_failure_is_reported_with_stage_and_traceback(fakevendor):
    reg = pa.PluginRegistry()
    recs = reg.discover()
    reg.load_all()
    assert len(recs) == len(fakevendor)  # nothing dropped
    by = {r.name: r for r in reg.records()}
    assert by["fv-good"].status == "loaded"
    bad = by["fv-badimport"]
    assert bad.status == "failed" and bad.error.stage == "import"
    assert "libvendor.so.3" in bad.error.message and "Traceback" in bad.error.traceback
    assert "fv_badimport/driver.py" in bad.error.traceback.replace(os.sep, "/")
    wrong = by["fv-wrongapi"]
    assert wrong.error.stage == "api_version" and "2.0" in wrong.error.message
    assert wrong.manifest is not None  # still listed with its manifest
    assert by["fv-badjson"].error.stage == "manifest"
    assert "JSONDecodeError" in by["fv-badjson"].error.message
    assert "no_such_vendor_pkg" in by["fv-missing"].error.message
    assert "package name" in by["fv-attr"].error.message
    assert "differs from entry-point name" in by["fv-misnamed"].error.message
    with pytest.raises(pa.PluginLoadError, match="api_version"):
        reg.load("fv-wrongapi")


def test_raising_in_connect_or_read_is_recorded(fakevendor):
    reg = pa.PluginRegistry()
    reg.discover()
    for mode, stage in (("raise_connect", "connect"), ("raise_read", "read")):
        dev = reg.create("fv-good", {"mode": mode})
        with pytest.raises(Exception) as ei:
            dev.connect(1.0)
            dev.read_angles()
        err = reg.record_failure("fv-good", stage, ei.value)
        assert err.stage == stage and "vendor bug" in err.message
        assert "Traceback" in err.traceback
    assert [e.stage for e in reg.get("fv-good").errors] == ["connect", "read"]


def test_duplicate_ids_are_reported_not_merged(fakevendor, monkeypatch):
    monkeypatch.setattr(pa, "_entry_points", lambda: [ep("fv-good", "fv_good")] * 2)
    reg = pa.PluginRegistry()
    recs = reg.discover()
    assert len(recs) == 2
    assert [r.status for r in recs] == ["discovered", "failed"]
    assert "duplicate plugin id" in recs[1].error.message


def test_settings_schema_validation(fakevendor):
    reg = pa.PluginRegistry()
    reg.discover()
    man = reg.get("fv-good").manifest
    assert man.validate_settings({}) == {"mode": "ok", "gain": 1.0}
    assert man.validate_settings({"gain": "2.5"})["gain"] == 2.5
    for bad, msg in (({"gain": 11}, "above the maximum"), ({"gain": "x"}, "must be a number"),
                     ({"mode": "fast"}, "must be one of"), ({"speed": 1}, "unknown settings"),
                     ({"gain": float("nan")}, "finite")):
        with pytest.raises(pa.SettingsError, match=msg):
            man.validate_settings(bad)


@pytest.mark.parametrize("plugin,host,ok", [("1.0", "1.0", True), ("1.0", "1.3", True),
                                            ("1.4", "1.3", False), ("2.0", "1.9", False),
                                            ("0.9", "1.0", False)])
def test_api_version_rule(plugin, host, ok):
    if ok:
        pa.check_api_version(plugin, host)
    else:
        with pytest.raises(ValueError):
            pa.check_api_version(plugin, host)


def test_builtin_plugins_found_through_installed_entry_points():
    names = {e.name for e in md.entry_points(group=GROUP)}
    assert BUILTIN <= names
    reg = pa.PluginRegistry()
    reg.discover()
    reg.load_all()
    recs = {r.id: r for r in reg.records()}
    for pid in BUILTIN:
        assert recs[pid].status == "loaded", recs[pid].error
    assert recs["stage2"].manifest.stage == "II"
    assert {r.id for r in reg.of_kind("device", "theodolite")} >= {
        "leica-geocom", "manual-theodolite", "sim-theodolite"}


@pytest.mark.parametrize("package,pid", [
    ("staralign.plugins.leica_geocom", "leica-geocom"),
    ("staralign.plugins.serial_star_tracker", "serial-star-tracker"),
    ("staralign.plugins.manual_theodolite", "manual-theodolite"),
    ("staralign.plugins.sim_devices.theodolite", "sim-theodolite"),
    ("staralign.plugins.operations.stage3", "stage3"),
])
def test_builtin_plugins_pass_conformance_kit(package, pid):
    kit.assert_plugin_conforms(package, pid)


def test_conformance_kit_checks_devices():
    from staralign.plugins.manual_theodolite.driver import ManualTheodolite

    dev = ManualTheodolite()
    dev.submit("10 00 00", "80 00 00")
    assert kit.check_plugin("staralign.plugins.manual_theodolite", "manual-theodolite",
                            dev) == []

    class Broken:
        def connect(self, t): ...

    assert kit.check_device(Broken(), "theodolite")  # lacks read_angles etc.


def test_operation_plugin_wraps_procedures_lazily():
    reg = pa.PluginRegistry()
    reg.discover()
    rec = reg.get("stage3")
    assert rec.manifest.extra["procedure"].startswith("staralign.core.flight:")
    op = reg.create("stage3")
    assert callable(op.run)


def test_cli_plugins_json_and_stderr(fakevendor, tmp_path):
    out = subprocess.run([sys.executable, "-m", "staralign", "plugins", "--json"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    got = {p["id"]: p for p in doc["plugins"]}
    assert BUILTIN <= set(got)
    assert all(got[p]["status"] == "loaded" for p in BUILTIN)
    assert got["leica-geocom"]["kind"] == "device"
    assert got["leica-geocom"]["device_type"] == "theodolite"
    assert got["stage1"]["kind"] == "operation"


def test_external_vendor_package_installed_with_pip(tmp_path):
    """The example vendor package, installed from its folder, is found via its entry point."""
    target = tmp_path / "site"
    build = tmp_path / "src"
    import shutil

    shutil.copytree(FIXTURES / "vendor_pkg", build)
    # build isolation fetches setuptools from the package index: bounded, skipped if offline
    try:
        kit.pip_install([build], target, timeout_s=180)
    except kit.PackageIndexUnavailable as exc:
        pytest.skip(f"package index unreachable, cannot build the vendor package: {exc}")
    env = dict(os.environ, PYTHONPATH=str(target))
    out = subprocess.run([sys.executable, "-m", "staralign", "plugins", "--json"],
                         capture_output=True, text=True, env=env, timeout=60)
    doc = {p["id"]: p for p in json.loads(out.stdout)["plugins"]}
    acme = doc["acme-theodolite"]
    assert acme["status"] == "loaded" and acme["distribution"] == "staralign-acme-theodolite"
    assert acme["version"] == "0.2.0"
    # and its driver works against an expected-protocol transcript
    sys.path.insert(0, str(target))
    try:
        from acme_theodolite.driver import AcmeTheodolite

        with kit.expected_protocol(AcmeTheodolite, [(b"A?\r\n", b"A,12.5,271.25,2\r\n")]) as d:
            rd = d.read_angles()
        assert rd.circle == "II" and math.isclose(rd.hz_deg, 12.5)
        assert math.isclose(rd.v_deg, 271.25)
    finally:
        sys.path.remove(str(target))


@pytest.fixture
def fake_dist_env(tmp_path):
    """The fake vendor packages as an installed distribution (a ``.dist-info`` with their entry
    points) on ``PYTHONPATH``, so the CLI in a subprocess discovers them as it would pip's."""
    site = tmp_path / "site"
    info = site / "staralign_fakevendor-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: staralign-fakevendor\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(
        f"[{GROUP}]\nfv-good = fv_good\nfv-badimport = fv_badimport\n"
        "fv-wrongapi = fv_wrongapi\nfv-badjson = fv_badjson\n")
    path = os.pathsep.join([str(site), str(FIXTURES / "fakevendor")])
    return dict(os.environ, PYTHONPATH=path)


def cli(*args, env):
    return subprocess.run([sys.executable, "-m", "staralign", *args], capture_output=True,
                          text=True, timeout=60, env=env)


def test_cli_plugins_reports_failures_with_name_and_traceback(fake_dist_env):
    out = cli("plugins", env=fake_dist_env)
    assert out.returncode == 0, out.stderr
    rows = {line.split()[0]: line for line in out.stdout.splitlines()}
    assert "loaded" in rows["fv-good"] and "Fake good" in rows["fv-good"]
    assert "failed (import: ImportError: libvendor.so.3" in rows["fv-badimport"]
    assert "failed (api_version:" in rows["fv-wrongapi"] and "2.0" in rows["fv-wrongapi"]
    assert "failed (manifest: JSONDecodeError" in rows["fv-badjson"]
    assert all("loaded" in rows[p] for p in BUILTIN)  # everything else keeps working
    err = out.stderr.replace(os.sep, "/")
    assert "plugin fv-badimport [staralign-fakevendor]: import failed" in err
    assert "Traceback (most recent call last)" in err and "fv_badimport/driver.py" in err
    assert "plugin fv-wrongapi [staralign-fakevendor]: api_version failed" in err
    doc = {p["id"]: p for p in json.loads(cli("plugins", "--json", env=fake_dist_env).stdout)
           ["plugins"]}
    bad = doc["fv-badimport"]
    assert bad["status"] == "failed" and bad["distribution"] == "staralign-fakevendor"
    assert "libvendor.so.3" in bad["reason"] and "Traceback" in bad["error"]["traceback"]
    assert doc["fv-good"]["status"] == "loaded" and doc["fv-good"]["version"] == "0.3.1"


def test_cli_device_read_reports_plugin_failures_with_traceback(fake_dist_env):
    cases = [(["--set", "mode=raise_connect"], 4, "connect", "RuntimeError: vendor bug in connect"),
             (["--set", "mode=raise_read"], 4, "read", "ZeroDivisionError: vendor bug in read"),
             ([], 2, "import", "ImportError: libvendor.so.3")]
    for extra, code, stage, text in cases:
        plugin = "fv-badimport" if stage == "import" else "fv-good"
        out = cli("device", "read", plugin, "--port", "x", *extra, env=fake_dist_env)
        assert out.returncode == code and out.stdout == ""
        first = next(x for x in out.stderr.splitlines() if x.startswith("staralign device read"))
        assert first.startswith(f"staralign device read {plugin}: plugin {plugin} ")
        assert stage in first and text in first
        assert "Traceback (most recent call last)" in out.stderr
    ok = cli("device", "read", "fv-good", "--port", "x", "--json", env=fake_dist_env)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["hz_deg"] == pytest.approx(10.0)


def test_pip_install_helper_says_clearly_when_the_index_is_unreachable(tmp_path):
    """With no index (a closed local port, no config, no find-links) the install test ends in
    seconds with a clear reason, or succeeds if this interpreter can build offline."""
    import time

    env = {k: v for k, v in os.environ.items() if not k.startswith("PIP_")}
    env.update(PIP_CONFIG_FILE=os.devnull, PIP_INDEX_URL="http://127.0.0.1:9/simple",
               PIP_NO_CACHE_DIR="1")
    import shutil

    src = tmp_path / "src"
    shutil.copytree(FIXTURES / "vendor_pkg", src)  # pip may build in the source tree
    t0 = time.monotonic()
    try:
        kit.pip_install([src], tmp_path / "site", timeout_s=60, env=env)
    except kit.PackageIndexUnavailable as exc:
        assert "package index" in str(exc) and "setuptools" in str(exc)
    else:
        assert kit._local_build_backend(sys.executable)  # built without the index
        assert (tmp_path / "site" / "acme_theodolite" / "plugin.json").is_file()
    assert time.monotonic() - t0 < 30
    with pytest.raises(kit.PackageIndexUnavailable, match="did not finish within"):
        kit.pip_install([src], tmp_path / "site2", timeout_s=0.01)
    with pytest.raises(RuntimeError, match="pip install failed"):
        kit.pip_install([tmp_path / "no-such-folder"], tmp_path / "site3", timeout_s=60)
