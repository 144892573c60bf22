"""Calibration report: the PDF renders, has pages, and its text carries the session's numbers."""
from __future__ import annotations

import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
from staralign.app import cli
from staralign.core import store as st
from staralign.core.rotations import format_dms, matrix_to_rotvec


@pytest.fixture(scope="module")
def scanned(tmp_path_factory):
    db = tmp_path_factory.mktemp("report") / "s.db"
    assert cli.main(["scan", "--simulated", "--db", str(db), "--points", "14", "--seed", "3",
                     "--operator", "A. Ivanova"]) == 0
    return db


def _pdftotext(pdf):
    if shutil.which("pdftotext") is None:
        pytest.skip("pdftotext not installed")
    return subprocess.run(["pdftotext", "-layout", str(pdf), "-"], capture_output=True,
                          text=True, check=True).stdout


def test_report_pdf_renders_and_contains_the_matrix_angles(scanned, tmp_path, artifacts_dir):
    pdf = tmp_path / "report.pdf"
    r = subprocess.run([sys.executable, "-m", "staralign", "report", "1", "--db", str(scanned),
                        "--pdf", str(pdf)], capture_output=True, text=True, timeout=120,
                       env={**__import__("os").environ, "QT_QPA_PLATFORM": "offscreen"})
    assert r.returncode == 0, r.stderr
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF") and len(data) > 5000
    if shutil.which("pdftoppm"):
        subprocess.run(["pdftoppm", "-png", "-r", "60", str(pdf), str(tmp_path / "page")],
                       check=True, timeout=60)
        pages = sorted(tmp_path.glob("page-*.png"))
        assert len(pages) >= 2
        shutil.copy(pages[0], artifacts_dir / "report-page-1.png")
    text = _pdftotext(pdf)
    # every transition's rotation angles, in DMS, computed here independently from the store
    s = st.open_store(scanned)
    results = s.results(1)
    sess = s.get_session(1)
    serials = [i.serial for i in s.instruments(1)]
    s.close()
    assert len(results) >= 1
    for res in results:
        rv = matrix_to_rotvec(np.asarray(res.matrix))
        for a in rv:
            assert format_dms(math.degrees(a), 1, signed=True) in text
        sig = np.sqrt(np.diag(res.covariance)) / (math.pi / 180 / 3600)
        assert f"{sig[2]:.2f}\"" in text  # roll sigma
    for needle in ["Calibration report", "A. Ivanova", sess.uuid, "virtual stand",
                   "M[st1.cube <- st1.internal]", "Signatures", "Checked by", "Approved by",
                   "Crosshair residuals", "chi-square", "predicted M[cube <- int]",
                   "achieved", *serials]:
        assert needle in text, needle
    # the residual table lists every star point of the scan
    for point in range(14):
        assert f"st1 point {point}" in text


def test_report_of_missing_session_is_a_clear_error(scanned, tmp_path, capsys):
    assert cli.main(["report", "99", "--db", str(scanned), "--pdf", str(tmp_path / "x.pdf")]) == 2
    err = capsys.readouterr().err
    assert "no session '99'" in err and "Traceback" not in err
    assert not (tmp_path / "x.pdf").exists()
