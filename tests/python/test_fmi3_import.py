"""The bench's FMI 3.0 import against FMPy: `harpoon-bench simulate` of the C test FMU with a
variable of every type (tests/c/fmi3_all_types) equals `fmpy.simulate_fmu` of it, value for
value (floats to the bit, integers of every width exactly, arrays element by element); and its
Discard mode ends the bench's run as an FMI 2.0 Discard does."""

import csv
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from conftest import HEADERS, ROOT, TARGET

SOURCE = ROOT / "tests/c/fmi3_all_types"

# Start values given to both tools (inputs and parameters, arrays too).
START = {
    "k": 3.0,
    "u_f64": 0.75,
    "u_f32": 0.1,
    "u_i8": -120,
    "u_u8": 200,
    "u_i16": -30000,
    "u_u16": 65500,
    "u_i32": -2147483000,
    "u_u32": 4294967000,
    "u_i64": -9223372036854775000,
    "u_u64": 18446744073709551000,
    "u_bool": False,
    "offsets": [4, 5, -6],
    "u_vec": [0.5, -1.25, 3.0],
}


@pytest.fixture(scope="module")
def fmu3(gcc, tmp_path_factory):
    if not (HEADERS / "fmi3Functions.h").is_file():
        pytest.fail(f"{HEADERS} has no fmi3Functions.h (FMPy's FMI 3.0 headers)")
    d = tmp_path_factory.mktemp("fmi3_all_types")
    lib = d / "fmi3_all_types.so"
    subprocess.run([gcc, "-shared", "-fPIC", "-O1", "-Wall", "-Wextra", "-Werror", "-std=c99",
                    "-I", str(HEADERS), str(SOURCE / "all_types.c"), "-o", str(lib), "-lm"],
                   check=True)
    path = d / "fmi3_all_types.fmu"
    with zipfile.ZipFile(path, "w") as z:
        z.write(SOURCE / "modelDescription.xml", "modelDescription.xml")
        z.write(lib, "binaries/x86_64-linux/fmi3_all_types.so")
    return path


def bench(*args):
    return subprocess.run(
        ["cargo", "run", "--release", "--quiet", "-p", "harpoon-bench", "--", *args],
        cwd=ROOT, capture_output=True, text=True, env=dict(os.environ))


def bench_starts():
    out = []
    for name, value in START.items():
        if isinstance(value, list):
            out += [f"{name}[{i + 1}]={v}" for i, v in enumerate(value)]
        else:
            out.append(f"{name}={str(value).lower() if isinstance(value, bool) else value}")
    return [a for s in out for a in ("--start", s)]


def test_bench_simulate_equals_fmpy(fmu3, tmp_path):
    out = tmp_path / "bench.csv"
    r = bench("simulate", str(fmu3), "--output", str(out), *bench_starts())
    assert r.returncode == 0, r.stderr
    with open(out) as f:
        rows = list(csv.DictReader(f))
    fmpy = simulate_fmu(str(fmu3), output_interval=0.01, start_values=dict(START))
    assert len(rows) == len(fmpy)
    np.testing.assert_array_equal([float(r["time"]) for r in rows], fmpy["time"])

    md = read_model_description(str(fmu3))
    compared, max_float_diff = 0, 0.0
    for v in md.modelVariables:
        if v.causality != "output" or v.name not in fmpy.dtype.names:
            continue
        ref = fmpy[v.name]
        if v.dimensions:
            # One bench column per element, row-major from 1: y_mat[1,1] ... y_mat[2,3].
            ref = ref.reshape(len(fmpy), -1)
            shape = ref.shape[1]
            names = [f"{v.name}[{k // 3 + 1},{k % 3 + 1}]" for k in range(shape)]
            got = np.array([[float(r[n]) for n in names] for r in rows])
        elif v.type in ("Float32", "Float64"):
            got = np.array([float(r[v.name]) for r in rows])
        elif v.type == "Boolean":
            assert [r[v.name] == "1" for r in rows] == [bool(x) for x in ref], v.name
            compared += 1
            continue
        else:
            # Integers of every width: compared as Python ints (no float rounding on either side).
            got = [int(r[v.name]) for r in rows]
            assert got == [int(x) for x in ref], v.name
            compared += 1
            continue
        if v.type == "Float32":
            # The bench records the f32's exact value; FMPy keeps the f32.
            assert np.array_equal(got, ref.astype(np.float64)), v.name
        else:
            max_float_diff = max(max_float_diff, float(np.max(np.abs(got - ref))))
            assert np.array_equal(got, ref), v.name
        compared += 1
    assert compared == 14  # every numeric output (String and Binary below), arrays included
    print(f"bench vs FMPy: {compared} outputs x {len(rows)} rows, max |diff| {max_float_diff}")
    # What FMPy does not record (String, Binary): the C formulas.
    last = rows[-1]
    assert last["y_str"] == "abc:in:100"
    assert last["y_bin"] == "0c0b0a64"


def test_bench_reports_an_fmi3_discard_as_an_early_end(fmu3, tmp_path):
    out = tmp_path / "discard.csv"
    r = bench("simulate", str(fmu3), "--output", str(out), "--start", "discard_at=0.255")
    assert r.returncode == 0, r.stderr
    assert "fmi3Discard at t = 0.25" in r.stderr and "0.255" in r.stderr, r.stderr
    with open(out) as f:
        times = [float(row["time"]) for row in csv.DictReader(f)]
    assert times[-1] == 0.255 and len(times) == 27


def test_bench_fmi3_import_under_valgrind_memcheck(fmu3, tmp_path):
    """The bench importing and stepping the FMI 3.0 FMU (every type, a state, strings and
    binaries crossing): no invalid access, no definite or indirect leak."""
    if os.environ.get("HARPOON_SKIP_VALGRIND") == "1":
        pytest.skip("HARPOON_SKIP_VALGRIND=1")
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind not installed")
    r = bench("info", str(fmu3))  # builds the binary if needed
    assert r.returncode == 0, r.stderr
    binary = TARGET / "release" / "harpoon-bench"
    r = subprocess.run(
        [valgrind, "--error-exitcode=99", "--leak-check=full",
         "--errors-for-leak-kinds=definite,indirect", "--show-leak-kinds=definite,indirect",
         str(binary), "simulate", str(fmu3), "--stop-time", "0.1", "--output",
         str(tmp_path / "v.csv"), "--start", "u_bin=0102", "--start", "u_vec[2]=7"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in r.stderr, r.stderr[-4000:]
