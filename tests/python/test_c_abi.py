"""A C program compiled against FMPy's shipped FMI 2.0 headers takes the address of every
exported function as the header's function-pointer type and links against each FMU's shared
library (a missing symbol or a changed ABI fails here), then drives it with a real C variadic
logger. The same program runs under valgrind memcheck (short, on by default; set
HARPOON_SKIP_VALGRIND=1 to skip)."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description

from conftest import HEADERS, IDENTIFIERS, fmu_path

SOURCE = Path(__file__).parent / "c" / "abi_check.c"


@pytest.fixture(scope="module")
def programs(gcc, shared_library, tmp_path_factory):
    out = {}
    for identifier in IDENTIFIERS:
        lib = shared_library[identifier]
        exe = tmp_path_factory.mktemp("abi") / f"abi_check_{identifier}"
        subprocess.run(
            [gcc, "-std=c11", "-Wall", "-Werror", "-g", f"-I{HEADERS}", str(SOURCE),
             "-o", str(exe), str(lib), f"-Wl,-rpath,{lib.parent}"],
            check=True,
        )
        out[identifier] = exe
    return out


def guid(identifier):
    return read_model_description(str(fmu_path(identifier))).guid


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_c_program_links_and_runs(programs, identifier):
    r = subprocess.run([str(programs[identifier]), guid(identifier), "3", "20"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("ok cycles=3")


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_valgrind_memcheck_finds_no_leak_or_invalid_access(programs, identifier):
    if os.environ.get("HARPOON_SKIP_VALGRIND") == "1":
        pytest.skip("HARPOON_SKIP_VALGRIND=1")
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind not installed")
    r = subprocess.run(
        [valgrind, "--error-exitcode=99", "--leak-check=full",
         "--errors-for-leak-kinds=definite,indirect", "--show-leak-kinds=definite,indirect",
         str(programs[identifier]), guid(identifier), "5", "10"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in r.stderr, r.stderr[-4000:]
