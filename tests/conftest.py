import os
import pathlib

import pytest

ARTIFACTS = pathlib.Path(__file__).parent / "artifacts"


@pytest.fixture
def artifacts_dir() -> pathlib.Path:
    """Folder for screenshots and other test artefacts (git-ignored)."""
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS


os.environ.setdefault("QT_API", "pyside6")
