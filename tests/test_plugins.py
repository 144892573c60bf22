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
BUILTIN_DEVICES = {"leica-geocom", "manual-theodolite", "serial-star-tracker", "sim-theodolite",
                   "sim-star-tracker"}
BUILTIN_OPERATIONS = {"stage1", "stage1-op1", "stage1-op2a", "stage1-op2b", "stage1-op34",
                      "stage2", "stage2-v1", "stage2-v2", "stage3"}
BUILTIN = BUILTIN_DEVICES | BUILTIN_OPERATIONS


def ep(name, value):
    return md.EntryPoint(name, value, GROUP)


FAKE_EPS = [("fv-good", "fv_good"), ("fv-badimport", "fv_badimport"),
            ("fv-wrongapi", "fv_wrongapi"), ("fv-badjson", "fv_badjson"),
            ("fv-missing", "no_such_vendor_pkg"), ("fv-attr", "fv_good:thing"),
            ("fv-misnamed", "fv_good"), ("fv-multi", "fv_multi"),
            ("fv-oldformat", "fv_oldformat")]


def expected_records(name, value):
    """How many records an entry point must give, from its fixture file read here directly:
    one per listed contribution, or one for a manifest that is unusable as a whole."""
    path = FIXTURES / "fakevendor" / value / "plugin.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return 1
    ok = ":" not in value and doc.get("name") == name and isinstance(doc.get("contributions"),
                                                                    list)
    return len(doc["contributions"]) if ok else 1


@pytest.fixture
def fakevendor(monkeypatch):
    monkeypatch.syspath_prepend(str(FIXTURES / "fakevendor"))
    for m in [m for m in sys.modules if m.startswith("fv_")]:
        monkeypatch.delitem(sys.modules, m)
    eps = [ep(n, v) for n, v in FAKE_EPS]
    monkeypatch.setattr(pa, "_entry_points", lambda: eps)
    return eps


def test_manifests_are_read_without_importing_plugin_code(fakevendor):
    reg = pa.PluginRegistry()
    reg.discover()
    assert not [m for m in sys.modules if m.startswith("fv_")]  # no package, no code
    good = reg.get("fv-good")
    assert good.status == "discovered" and good.manifest.version == "0.3.1"
    factory = reg.load("fv-good")
    assert "fv_good.driver" in sys.modules and good.status == "loaded"
    assert reg.load("fv-good") is factory  # imported once
    reg.load("fv-multi-theo")  # one contribution loaded: its siblings' code is not imported
    assert "fv_multi.devices" in sys.modules and "fv_multi.ops" not in sys.modules


def test_every_failure_is_reported_with_stage_and_traceback(fakevendor):
    reg = pa.PluginRegistry()
    recs = reg.discover()
    reg.load_all()
    assert len(recs) == sum(expected_records(n, v) for n, v in FAKE_EPS)  # nothing dropped
    by = {r.id: r for r in reversed(reg.records())}  # a duplicate id: the first one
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
    assert "single-contribution manifest" in by["fv-oldformat"].error.message
    for whole in ("fv-badjson", "fv-missing", "fv-attr", "fv-misnamed", "fv-oldformat"):
        assert by[whole].manifest is None and by[whole].kind == "unknown"
        assert "Traceback" in by[whole].error.traceback
    with pytest.raises(pa.PluginLoadError, match="api_version"):
        reg.load("fv-wrongapi")


def test_one_manifest_lists_several_contributions_each_reported_alone(fakevendor):
    reg = pa.PluginRegistry()
    reg.discover()
    reg.load_all()
    multi = [r for r in reg.records() if r.name == "fv-multi"]
    doc = json.loads((FIXTURES / "fakevendor" / "fv_multi" / "plugin.json").read_text())
    assert len(multi) == len(doc["contributions"])
    assert all(r.value == "fv_multi" for r in multi)
    by = {r.id: r for r in reversed(multi)}  # a duplicate id: the first one
    assert by["fv-multi-theo"].status == "loaded"
    assert by["fv-multi-theo"].manifest.device_type == "theodolite"
    assert by["fv-multi-op"].status == "loaded" and by["fv-multi-op"].kind == "operation"
    broken = by["fv-multi-broken"]
    assert broken.error.stage == "import" and "libmulti.so.1" in broken.error.message
    assert "fv_multi/broken.py" in broken.error.traceback.replace(os.sep, "/")
    future = by["fv-multi-future"]
    assert future.error.stage == "api_version" and "1.9" in future.error.message
    nofactory = by["fv-multi-nofactory"]
    assert nofactory.error.stage == "manifest" and "factory" in nofactory.error.message
    assert nofactory.manifest is None and "Traceback" in nofactory.error.traceback
    assert by["fv-multi[5]"].error.stage == "manifest"  # a non-object entry, by its position
    assert "JSON object" in by["fv-multi[5]"].error.message
    dups = [r for r in multi if r.id in ("fv-multi-theo", "fv-good") and r.error
            and r.error.stage == "entry_point"]
    assert len(dups) == 2 and all("duplicate plugin id" in r.error.message for r in dups)
    assert any("plugin fv-good" in r.error.message for r in dups)  # names the first provider
    assert reg.get("fv-good").manifest.display_name == "Fake good"  # the first one is kept
    dev = reg.create("fv-multi-theo", {"port": "x"})
    assert math.isclose(dev.read_angles().hz_deg, 20.0)
    res = reg.create("fv-multi-op", {"key": "c<-d"}).run({})
    assert list(res.matrices) == ["c<-d"]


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


def test_plugin_manifest_validation_lists_every_problem():
    doc = json.loads((FIXTURES / "fakevendor" / "fv_multi" / "plugin.json").read_text())
    with pytest.raises(ValueError) as ei:
        pa.PluginManifest.from_dict(doc)
    text = str(ei.value)
    for part in ("fv-multi-nofactory", "fv-multi[5]", "fv-multi-theo: id listed twice"):
        assert part in text
    good = dict(doc, contributions=[c for c in doc["contributions"]
                                    if isinstance(c, dict) and "factory" in c][:2])
    man = pa.PluginManifest.from_dict(good)
    assert [m.id for m in man.contributions] == ["fv-multi-theo", "fv-multi-op"]
    assert man.contribution("fv-multi-op").kind == "operation"
    with pytest.raises(KeyError, match="no contribution 'nope'"):
        man.contribution("nope")
    for bad, text in (([], "JSON object"), ({"name": "x"}, "contributions"),
                      ({"name": "", "contributions": [{}]}, "'name'"),
                      ({"name": "x", "contributions": [], "extra": 1}, "unknown keys")):
        with pytest.raises(ValueError, match=text):
            pa.PluginManifest.from_dict(bad)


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


def test_builtin_contributions_come_from_one_manifest_of_the_distribution():
    own = [e for e in md.entry_points(group=GROUP) if e.dist and e.dist.name == "staralign"]
    assert [(e.name, e.value) for e in own] == [("staralign", pa.BUILTIN_PACKAGE)]
    man = pa.read_plugin_manifest()
    assert man.name == "staralign"
    assert {m.id for m in man.contributions if m.kind == "device"} == BUILTIN_DEVICES
    assert {m.id for m in man.contributions if m.kind == "operation"} == BUILTIN_OPERATIONS
    from importlib import resources

    root = resources.files(pa.BUILTIN_PACKAGE)  # no per-contribution manifests are left
    found = []

    def walk(node, rel):
        for child in node.iterdir():
            if child.is_dir():
                walk(child, f"{rel}{child.name}/")
            elif child.name == pa.MANIFEST_FILE:
                found.append(rel + child.name)

    walk(root, "")
    assert found == [pa.MANIFEST_FILE]


def test_builtin_plugins_found_through_installed_entry_points():
    reg = pa.PluginRegistry()
    reg.discover()
    reg.load_all()
    recs = {r.id: r for r in reg.records()}
    for pid in BUILTIN:
        assert recs[pid].status == "loaded", recs[pid].error
        assert recs[pid].distribution == "staralign" and recs[pid].name == "staralign"
    assert recs["stage2"].manifest.stage == "II"
    assert {r.id for r in reg.of_kind("device", "theodolite")} >= {
        "leica-geocom", "manual-theodolite", "sim-theodolite"}
    for pid in ("leica-geocom", "sim-theodolite"):
        assert "fine_adjust" in recs[pid].manifest.capabilities


def test_builtin_plugins_pass_conformance_kit():
    assert kit.check_plugin(pa.BUILTIN_PACKAGE) == []
    for pid in sorted(BUILTIN):
        kit.assert_plugin_conforms(pa.BUILTIN_PACKAGE, pid)


def test_conformance_kit_checks_devices(fakevendor):
    from staralign.plugins.manual_theodolite.driver import ManualTheodolite

    dev = ManualTheodolite()
    dev.submit("10 00 00", "80 00 00")
    assert kit.check_plugin(pa.BUILTIN_PACKAGE, "manual-theodolite", dev) == []
    # several device contributions: the kit must be told which one the device is
    problems = kit.check_plugin(pa.BUILTIN_PACKAGE, device=ManualTheodolite())
    assert any("name the device contribution" in p for p in problems)
    assert any("no contribution 'nope'" in p
               for p in kit.check_plugin(pa.BUILTIN_PACKAGE, "nope"))

    class Broken:
        def connect(self, t): ...

    assert kit.check_device(Broken(), "theodolite")  # lacks read_angles etc.
    # a manifest with bad contributions: every one named at once
    (problem,) = kit.check_plugin("fv_multi")
    assert "fv-multi-nofactory" in problem and "fv-multi[5]" in problem
    old = kit.check_plugin("fv_oldformat")
    assert len(old) == 1 and "single-contribution manifest" in old[0]
    bad = kit.check_plugin("fv_badimport")
    assert any("no 'port' setting" in p for p in bad)
    assert any("failed at import" in p and "libvendor.so.3" in p for p in bad)


def test_operation_plugin_wraps_procedures_lazily():
    reg = pa.PluginRegistry()
    reg.discover()
    rec = reg.get("stage3")
    assert rec.manifest.extra["procedure"].startswith("staralign.core.flight:")
    op = reg.create("stage3")
    assert callable(op.run)


def test_cli_plugins_json_and_stderr(tmp_path, run_cli):
    out = run_cli("plugins", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    got = {p["id"]: p for p in doc["plugins"]}
    assert BUILTIN <= set(got)
    assert all(got[p]["status"] == "loaded" for p in BUILTIN)
    assert got["leica-geocom"]["kind"] == "device"
    assert got["leica-geocom"]["device_type"] == "theodolite"
    assert got["stage1"]["kind"] == "operation"
    assert {got[p]["entry_point"] for p in BUILTIN} == {"staralign = staralign.plugins"}
    assert {got[p]["distribution"] for p in BUILTIN} == {"staralign"}


@pytest.mark.slow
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
    out = subprocess.run([sys.executable, "-m", "staralign.app", "plugins", "--json"],
                         capture_output=True, text=True, env=env, timeout=60)
    doc = {p["id"]: p for p in json.loads(out.stdout)["plugins"]}
    manifest = json.loads((FIXTURES / "vendor_pkg" / "acme_theodolite" / "plugin.json")
                          .read_text())
    listed = {c["id"]: c for c in manifest["contributions"]}
    assert len(listed) == 2  # one distribution, two devices, one entry point
    for pid, c in listed.items():
        acme = doc[pid]
        assert acme["status"] == "loaded", acme["error"]
        assert acme["distribution"] == "staralign-acme-theodolite"
        assert acme["entry_point"] == "staralign-acme-theodolite = acme_theodolite"
        assert acme["version"] == c["version"]
    assert doc["acme-theodolite"]["version"] != doc["acme-theodolite-bt"]["version"]
    assert all(doc[p]["status"] == "loaded" for p in BUILTIN)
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
        "fv-wrongapi = fv_wrongapi\nfv-badjson = fv_badjson\nfv-multi = fv_multi\n")
    path = os.pathsep.join([str(site), str(FIXTURES / "fakevendor")])
    return dict(os.environ, PYTHONPATH=path)


def cli(*args, env):
    return subprocess.run([sys.executable, "-m", "staralign.app", *args], capture_output=True,
                          text=True, timeout=60, env=env)


def test_cli_plugins_reports_failures_with_name_and_traceback(fake_dist_env):
    out = cli("plugins", env=fake_dist_env)
    assert out.returncode == 0, out.stderr
    rows = {}
    for line in out.stdout.splitlines():
        rows.setdefault(line.split()[0], line)  # a duplicate id: the first one
    dup = [ln for ln in out.stdout.splitlines() if ln.split()[0] == "fv-good"][1:]
    assert len(dup) == 1 and "failed (entry_point: duplicate plugin id" in dup[0]
    assert "loaded" in rows["fv-good"] and "Fake good" in rows["fv-good"]
    assert "failed (import: ImportError: libvendor.so.3" in rows["fv-badimport"]
    assert "failed (api_version:" in rows["fv-wrongapi"] and "2.0" in rows["fv-wrongapi"]
    assert "failed (manifest: JSONDecodeError" in rows["fv-badjson"]
    assert "loaded" in rows["fv-multi-theo"] and "loaded" in rows["fv-multi-op"]
    assert "failed (import: ImportError: libmulti.so.1" in rows["fv-multi-broken"]
    assert "failed (manifest:" in rows["fv-multi-nofactory"]
    assert all("loaded" in rows[p] for p in BUILTIN)  # everything else keeps working
    for pid in ("fv-good", "fv-badimport", "fv-multi-theo", "fv-multi-broken"):
        assert rows[pid].split()[3] == "staralign-fakevendor"  # the distribution column
    for pid in BUILTIN:
        assert rows[pid].split()[3] == "staralign"
    err = out.stderr.replace(os.sep, "/")
    assert "plugin fv-badimport [staralign-fakevendor]: import failed" in err
    assert "Traceback (most recent call last)" in err and "fv_badimport/driver.py" in err
    assert "plugin fv-wrongapi [staralign-fakevendor]: api_version failed" in err
    assert "plugin fv-multi-broken [staralign-fakevendor]: import failed" in err
    assert "fv_multi/broken.py" in err
    doc = {p["id"]: p for p in reversed(json.loads(cli("plugins", "--json",
                                                       env=fake_dist_env).stdout)["plugins"])}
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


@pytest.mark.slow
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


def test_every_source_folder_is_a_declared_package(run_cli):
    """A folder that Python can import but ``[tool.setuptools] packages`` does not list draws a
    setuptools warning and its files may be left out of the wheel; ``staralign`` itself is a
    namespace package with no folder of its own; the version comes from the metadata."""
    tomllib = pytest.importorskip("tomllib")
    root = pathlib.Path(__file__).resolve().parents[1]
    conf = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    declared = set(conf["packages"])
    found = set()
    for pkg, d in conf["package-dir"].items():
        base = root / d
        for folder in [base, *(p for p in base.rglob("*") if p.is_dir())]:
            parts = folder.relative_to(base).parts
            if "__pycache__" in parts or not all(p.isidentifier() for p in parts):
                continue
            if any(f.is_file() for f in folder.iterdir()):
                found.add(".".join([pkg, *parts]))
    assert found <= declared, sorted(found - declared)
    for pkg in declared:
        top, _, rest = pkg.partition(".")[2].partition(".")
        folder = root / conf["package-dir"][f"staralign.{top}"] / rest.replace(".", "/")
        assert folder.is_dir(), pkg
    assert "staralign" not in declared and not (root / "staralign").exists()
    import staralign

    assert getattr(staralign, "__file__", None) is None  # a namespace package
    out = run_cli("--version")
    assert out.stdout.strip() == f"staralign {md.version('staralign')}"
