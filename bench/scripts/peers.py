"""The flip system timed in one run on the same FMUs: the bench, libcosim (libcosimpy) and FMPy.

    .venv/bin/python bench/scripts/peers.py FMU_DIR BENCH_JSON [--rounds N]

FMU_DIR holds harpoon_plant.fmu and harpoon_controller.fmu (FMI 2.0, scripts/build-fmus);
BENCH_JSON is the bench's own in-loop measurement of systems/flip180.toml on those FMUs (one JSON
object per line, as `bench/tests/throughput.rs`'s `flip_in_loop_json` prints them; the best is
taken). The peers run the same system: plant (h_max 1 ms) and controller, 5 ms step, 1 s,
default start values, the attitude and rates, the command and the fire latch connected.

- libcosim: libcosimpy's fixed-step (Jacobi) execution with the system's start values and the
  connections of tests/python/masters.py; timed is `step(200)`, one call into libcosim's own loop, after a
  first `step(1)` that initializes (libcosim enters and leaves initialization mode there).
- FMPy: `bench/scripts/fmpy_throughput.py`'s `FMU2Slave` loop (Python calls per step).

Each peer is run `--rounds` times (default 5) and its best in-loop time kept, alternating
peers so that the machine's state is shared. Prints one line per master (ms per simulated
second and x real time) and the ratios, then one JSON line with every number and every round;
warns (stderr) when a series' rounds spread by more than 30 %, a sign of a busy machine.
"""
import argparse
import json
import math
import os
import sys
import time
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmpy_throughput  # noqa: E402

SYSTEM = Path(__file__).resolve().parents[2] / "systems" / "flip180.toml"
H = 0.005
STOP = 1.0
STEPS = round(STOP / H)

R = [f"R_{i}{j}" for i in "123" for j in "123"]
W = ["omega_b_x", "omega_b_y", "omega_b_z"]
CMD = ["omega_cmd_x", "omega_cmd_y", "omega_cmd_z"]


def start_values():
    """The start values of systems/flip180.toml per unit (what the bench's run sets)."""
    with open(SYSTEM, "rb") as f:
        units = tomllib.load(f)["unit"]
    return {u["name"]: u.get("start", {}) for u in units}


def libcosim_flip(fmu_dir):
    """Seconds for the 200 steps of the flip inside libcosim (after its initializing step)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    idx, refs = {}, {}
    for unit in ("plant", "controller"):
        path = Path(fmu_dir) / f"harpoon_{unit}.fmu"
        idx[unit] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name=unit))
        refs[unit] = {v.name.decode(): v.reference for v in ex.slave_variables(idx[unit])}
    kinds = {}
    for unit in ("plant", "controller"):
        kinds[unit] = {v.name.decode(): v.type for v in ex.slave_variables(idx[unit])}
    for unit, values in start_values().items():
        for name, value in values.items():
            if isinstance(value, bool):
                ex.boolean_initial_value(idx[unit], refs[unit][name], value)
            elif isinstance(value, int) and kinds[unit][name] == CosimVariableType.INTEGER:
                ex.integer_initial_value(idx[unit], refs[unit][name], value)
            else:
                ex.real_initial_value(idx[unit], refs[unit][name], float(value))
    for name in CMD:
        ex.connect_real_variables(idx["controller"], refs["controller"][name],
                                  idx["plant"], refs["plant"][name])
    ex.connect_boolean_variables(idx["controller"], refs["controller"]["fire"],
                                 idx["plant"], refs["plant"]["fire"])
    for name in R + W:
        ex.connect_real_variables(idx["plant"], refs["plant"][name],
                                  idx["controller"], refs["controller"][name])
    ex.step(1)
    t0 = time.perf_counter()
    ok = ex.step(STEPS - 1)
    wall = time.perf_counter() - t0
    if not ok:
        raise RuntimeError("libcosim: a step failed")
    # Scaled to the whole second (the first step also initialized, so it is not timed).
    return wall * STEPS / (STEPS - 1)


def fmpy_flip(fmu_dir):
    """Seconds for the 200 steps of the flip in FMPy's FMU2Slave loop."""
    steps_per_s = fmpy_throughput.flip(str(Path(fmu_dir) / "harpoon_plant.fmu"),
                                       str(Path(fmu_dir) / "harpoon_controller.fmu"),
                                       steps=STEPS, h=H)
    return STEPS / steps_per_s


def bench_rounds(path):
    """The bench's in-loop seconds of every round, by mode: `in_loop_s` (recording to
    results.csv), `in_memory_s` (recording in memory only), `bare_s` (without observers)."""
    rounds = {"in_loop_s": [], "in_memory_s": [], "bare_s": []}
    for line in Path(path).read_text().splitlines():
        line = line.strip()
        if not line.startswith("{"):
            continue
        d = json.loads(line)
        for mode, times in rounds.items():
            if mode in d:
                times.append(d[mode])
    if not rounds["in_loop_s"]:
        raise RuntimeError(f"{path}: no bench measurement")
    return rounds


# A series whose slowest round took this much longer than its fastest was measured on a busy
# machine (on an idle one the rounds agree to a few per cent).
NOISY = 1.3


def noisy(series):
    """The names of the series (name -> seconds per round) whose rounds spread beyond
    `NOISY`, with their spread (slowest / fastest)."""
    return {name: max(t) / min(t) for name, t in series.items()
            if len(t) > 1 and max(t) > NOISY * min(t)}


def line(name, seconds):
    per_sim_s = seconds / STOP
    return f"{name:<36} {per_sim_s * 1e3:8.3f} ms per simulated s  {STOP / seconds:8.0f}x real time"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fmu_dir")
    ap.add_argument("bench_json")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    peers = {"libcosim": [], "fmpy": []}
    for _ in range(args.rounds):
        peers["libcosim"].append(libcosim_flip(args.fmu_dir))
        peers["fmpy"].append(fmpy_flip(args.fmu_dir))
    best = {name: min(t) for name, t in peers.items()}
    rounds = bench_rounds(args.bench_json)
    bench = min(rounds["in_loop_s"])
    memory = min(rounds["in_memory_s"], default=math.inf)
    bare = min(rounds["bare_s"], default=math.inf)
    print(line("bench (in-loop, results.csv)", bench))
    if math.isfinite(memory):
        print(line("bench (in-loop, recorder in memory)", memory))
    if math.isfinite(bare):
        print(line("bench (in-loop, no observers)", bare))
    print(line("libcosim (libcosimpy, step(n))", best["libcosim"]))
    print(line("FMPy (FMU2Slave loop)", best["fmpy"]))
    print(f"bench/FMPy: {best['fmpy'] / bench:.1f}x faster   "
          f"bench/libcosim: {best['libcosim'] / bench:.1f}x faster")
    series = {f"bench {mode}": t for mode, t in rounds.items()}
    series.update({f"{name} in_loop_s": t for name, t in peers.items()})
    busy = noisy(series)
    if busy:
        spread = ", ".join(f"{name} {100 * (x - 1):.0f} %" for name, x in busy.items())
        print(f"bench-peers: warning: rounds differ by more than {100 * (NOISY - 1):.0f} % "
              f"({spread}): the machine was busy; the best round of each is reported, but "
              "its ratios may be off. Rerun on an idle machine.", file=sys.stderr)
    try:
        load = Path("/proc/loadavg").read_text().split()[:3]
    except OSError:
        load = []
    print(json.dumps({
        "steps": STEPS, "step_size": H, "stop_time": STOP,
        "bench_in_loop_s": bench,
        "bench_in_memory_s": memory if math.isfinite(memory) else None,
        "bench_bare_s": bare if math.isfinite(bare) else None,
        "libcosim_in_loop_s": best["libcosim"], "fmpy_in_loop_s": best["fmpy"],
        "bench_real_time": STOP / bench, "libcosim_real_time": STOP / best["libcosim"],
        "fmpy_real_time": STOP / best["fmpy"],
        "ratio_fmpy": best["fmpy"] / bench, "ratio_libcosim": best["libcosim"] / bench,
        "loadavg": load, "cpu": _cpu(), "nproc": os.cpu_count(),
        "rounds": series, "noisy": sorted(busy),
    }))


def _cpu():
    try:
        for row in Path("/proc/cpuinfo").read_text().splitlines():
            if row.startswith("model name"):
                return row.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


if __name__ == "__main__":
    main()
