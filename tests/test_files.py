import pytest
from staralign.core.files import write_text_atomic


def test_atomic_write_replaces_whole_or_keeps_the_old_file(tmp_path, monkeypatch):
    f = tmp_path / "out.json"
    write_text_atomic(f, "old\n")
    assert f.read_text() == "old\n"

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr("staralign.core.files.os.replace", boom)
    with pytest.raises(OSError, match="disk full"):
        write_text_atomic(f, "new\n")
    assert f.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]  # no temporary left
    monkeypatch.undo()
    write_text_atomic(f, "a\r\nb\n", newline="")
    assert f.read_bytes() == b"a\r\nb\n"
