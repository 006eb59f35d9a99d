"""Shared fixtures of the FMU tests: where `scripts/build-fmus` put the FMUs, and their
extracted contents. Run `scripts/build-fmus` first (it respects CARGO_TARGET_DIR, as do these
tests)."""

import os
import shutil
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
TARGET = _target if _target.is_absolute() else ROOT / _target
FMU_DIR = TARGET / "fmu"
IDENTIFIERS = ("harpoon_plant", "harpoon_controller")
FMPY_DIR = Path(__import__("fmpy").__file__).parent
HEADERS = FMPY_DIR / "c-code"
XSD = FMPY_DIR / "schema" / "fmi2" / "fmi2ModelDescription.xsd"


def fmu_path(identifier: str) -> Path:
    path = FMU_DIR / f"{identifier}.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run scripts/build-fmus first")
    return path


@pytest.fixture(scope="session")
def plant_fmu() -> Path:
    return fmu_path("harpoon_plant")


@pytest.fixture(scope="session")
def controller_fmu() -> Path:
    return fmu_path("harpoon_controller")


@pytest.fixture(scope="session")
def extracted(tmp_path_factory):
    """identifier -> directory with the unzipped FMU."""
    dirs = {}
    for identifier in IDENTIFIERS:
        d = tmp_path_factory.mktemp(identifier)
        with zipfile.ZipFile(fmu_path(identifier)) as z:
            z.extractall(d)
        dirs[identifier] = d
    return dirs


@pytest.fixture(scope="session")
def shared_library(extracted):
    """identifier -> path of binaries/linux64/<identifier>.so."""
    return {i: extracted[i] / "binaries" / "linux64" / f"{i}.so" for i in IDENTIFIERS}


@pytest.fixture(scope="session")
def gcc():
    path = shutil.which("gcc") or shutil.which("cc")
    if path is None:
        pytest.skip("no C compiler")
    return path
