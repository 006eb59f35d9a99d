"""Shared fixtures of the FMU tests: where `scripts/build-fmus` put the FMUs (FMI 2.0 in
target/fmu, FMI 3.0 in target/fmu/fmi3), and their extracted contents. Run `scripts/build-fmus` first (it respects CARGO_TARGET_DIR, as do these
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
FMU3_DIR = FMU_DIR / "fmi3"
IDENTIFIERS = ("harpoon_plant", "harpoon_controller")
FMPY_DIR = Path(__import__("fmpy").__file__).parent
HEADERS = FMPY_DIR / "c-code"
XSD = FMPY_DIR / "schema" / "fmi2" / "fmi2ModelDescription.xsd"
XSD3 = FMPY_DIR / "schema" / "fmi3" / "fmi3ModelDescription.xsd"


def fmu_path(identifier: str, fmi_version: int = 2) -> Path:
    path = (FMU3_DIR if fmi_version == 3 else FMU_DIR) / f"{identifier}.fmu"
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


@pytest.fixture(scope="session")
def extracted3(tmp_path_factory):
    """identifier -> directory with the unzipped FMI 3.0 FMU."""
    dirs = {}
    for identifier in IDENTIFIERS:
        d = tmp_path_factory.mktemp(identifier + "_fmi3")
        with zipfile.ZipFile(fmu_path(identifier, 3)) as z:
            z.extractall(d)
        dirs[identifier] = d
    return dirs


@pytest.fixture(scope="session")
def shared_library3(extracted3):
    """identifier -> path of the FMI 3.0 FMU's binaries/x86_64-linux/<identifier>.so."""
    return {i: extracted3[i] / "binaries" / "x86_64-linux" / f"{i}.so" for i in IDENTIFIERS}
