"""The flip under every master (issue 9): the same two FMUs, 5 ms, 1 s, default parameters and
only the attitude, command and fire connected, run by

- the bench: `feedthrough`, `parallel` (Jacobi) and `gauss-seidel` in both orders;
- libcosim through libcosimpy's API, and libcosim loading the bench's `.ssp` export;
- FMU containers of both FMUs (fmu-manipulation-toolbox's `fmucontainer`), parallel and
  sequential in both orders, simulated by FMPy;
- plain FMPy loops: one that sets the attitude and reads the command at the same point, one that
  reads outputs right after `doStep` and sets inputs after.

Every run is judged by the same rules on the plant's own record (`cmd_applied_*`: what each step
applied, `t_fired`, the attitude): fire time and attitude error when the gear left, gear hit,
largest error from 0.5 s to 1 s, largest applied command, and the governor's constraints for the
command the plant received (its reference within `gov_theta_max` of the plant's attitude when it
started to apply; eq. 4 at the step `h` for `J_b (W_b + h u)` with the plant's rate `W_b`).

    .venv/bin/python tests/python/masters.py            # prints the table
    .venv/bin/python tests/python/masters.py --bless    # also writes it into bench/README.md

`test_masters.py` runs it in CI: the acceptance of issue 9 per run, and the README table equal
to the fresh one.
"""

import csv
import math
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
_target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
TARGET = _target if _target.is_absolute() else ROOT / _target
FMU_DIR = TARGET / "fmu"
SSP_DIR = TARGET / "ssp"
BENCH = TARGET / "release" / "harpoon-bench"
README = ROOT / "bench" / "README.md"
TABLE_BEGIN = "<!-- masters table: tests/python/masters.py --bless -->"
TABLE_END = "<!-- end of masters table -->"

CASES = ("flip180", "flip120", "roll20-pitch60")
H = 0.005
STOP = 1.0
THETA_MAX = math.radians(70.0)
CMD_BOUND = 0.9 * 150.0

R = [f"R_{i}{j}" for i in "123" for j in "123"]
CMD = ["omega_cmd_x", "omega_cmd_y", "omega_cmd_z"]
PLANT_REC = R + ["omega_b_x", "omega_b_y", "omega_b_z", "cmd_applied_x", "cmd_applied_y",
                 "cmd_applied_z", "t_fired"]
PLANT_BOOL = ["gear_fired", "gear_hit"]
CTL_REC = CMD + ["ref_q_w", "ref_q_x", "ref_q_y", "ref_q_z", "u_x", "u_y", "u_z",
                 "loop_delay_used"]
CTL_BOOL = ["fire"]


# -- the cases ------------------------------------------------------------------------------

def case(name):
    """Start values and desired attitude of a shipped system, systems/NAME.toml."""
    with open(ROOT / "systems" / f"{name}.toml", "rb") as f:
        sys_file = tomllib.load(f)
    units = {u["name"]: u.get("start", {}) for u in sys_file["unit"]}
    c = units["controller"]
    return {
        "name": name,
        "plant": units["plant"],
        "controller": c,
        "desired": (c.get("roll_d", 0.0), c.get("pitch_d", math.pi), c.get("yaw_d", 0.0)),
    }


def connections():
    """`(from unit, from var, to unit, to var)`: the attitude, the command and the fire latch."""
    out = [("controller", n, "plant", n) for n in CMD + ["fire"]]
    out += [("plant", n, "controller", n) for n in R]
    return out


def fmu(identifier):
    path = FMU_DIR / f"{identifier}.fmu"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run scripts/build-fmus first")
    return path


# -- the record -----------------------------------------------------------------------------

class Record:
    """Values of the plant and controller at each communication point t_k = k h."""

    def __init__(self):
        self.rows = []

    def add(self, t, values):
        self.rows.append((t, dict(values)))

    def column(self, name):
        return np.array([float(v[name]) for _, v in self.rows])

    @property
    def time(self):
        return np.array([t for t, _ in self.rows])


def rotation_zyx(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def angle_between(a, b):
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


def quat_matrix(w, x, y, z):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def hat(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def body_inertia():
    """J_b of the plant's default parameters (the controller's nominal model is the same)."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu("harpoon_plant")))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None
             and v.name.startswith("J_body_")}
    return np.diag([start["J_body_xx"], start["J_body_yy"], start["J_body_zz"]])


def eq4_margin(j, h, pi):
    """Smallest eigenvalue of (h hat(Pi))^2 + 4 J_d^2, relative to 4 |J_d|^2 (eq. 4 holds iff
    >= 0)."""
    jd = np.trace(j) / 2.0 * np.eye(3) - j
    m = (h * hat(pi)) @ (h * hat(pi)) + 4.0 * jd @ jd
    return float(np.linalg.eigvalsh(0.5 * (m + m.T)).min() / (4.0 * np.sum(jd * jd)))


def judge(c, rec):
    """The numbers of one run, from the plant's record."""
    t = rec.time
    rd = rotation_zyx(*c["desired"])
    rs = [np.array([[float(v[f"R_{i}{j}"]) for j in "123"] for i in "123"]) for _, v in rec.rows]
    err = np.array([angle_between(rd, r) for r in rs])
    fired = bool(rec.rows[-1][1]["gear_fired"])
    t_fire = float(rec.rows[-1][1]["t_fired"]) if fired else None
    k_fire = int(np.argmin(np.abs(t - t_fire))) if fired else None
    applied = np.stack([rec.column(f"cmd_applied_{a}") for a in "xyz"], axis=1)
    cmds = np.stack([rec.column(n) for n in CMD], axis=1)
    late = (t >= 0.5 - 1e-9) & (t <= STOP + 1e-9)
    # Which controller row a plant step's command came from: the same point (read at the start
    # of the step it applied over) or the next (read after the controller stepped first).
    offsets = {}
    for off in (0, 1):
        offsets[off] = sum(
            1 for j in range(1, len(t))
            if 0 <= j - 1 + off < len(t) and np.array_equal(cmds[j - 1 + off], applied[j])
            and np.any(applied[j] != 0.0))
    off = max(offsets, key=offsets.get)
    j_b = body_inertia()
    worst_angle, worst_mv, unmatched = 0.0, math.inf, 0
    for j in range(1, len(t)):
        if not np.any(applied[j] != 0.0):
            continue
        i = j - 1 + off
        if i >= len(t) or not np.array_equal(cmds[i], applied[j]):
            unmatched += 1
            continue
        v = rec.rows[i][1]
        gamma = quat_matrix(v["ref_q_w"], v["ref_q_x"], v["ref_q_y"], v["ref_q_z"])
        worst_angle = max(worst_angle, angle_between(gamma, rs[j - 1]))
        w = np.array([rec.rows[j - 1][1][f"omega_b_{a}"] for a in "xyz"], dtype=float)
        u = np.array([v["u_x"], v["u_y"], v["u_z"]], dtype=float)
        worst_mv = min(worst_mv, eq4_margin(j_b, H, j_b @ (w + H * u)))
    return {
        "fired": fired,
        "t_fire": t_fire,
        "err_at_fire": math.degrees(err[k_fire]) if fired else None,
        "gear_hit": bool(rec.rows[-1][1]["gear_hit"]),
        "max_err_late": math.degrees(float(err[late].max())),
        "max_cmd": float(np.linalg.norm(applied, axis=1).max()),
        "max_ref_angle": math.degrees(worst_angle),
        "min_eq4_margin": worst_mv,
        "unmatched": unmatched,
        "delay": float(rec.rows[-1][1]["loop_delay_used"]),
    }


def acceptance(c, m):
    """Issue 9's acceptance for one run: a list of what fails (empty when it holds)."""
    bad = []
    if c["name"] == "flip180":
        if not m["fired"] or m["t_fire"] > 0.30 + 1e-9:
            bad.append(f"fire at {m['t_fire']} s (<= 0.30)")
        elif m["err_at_fire"] > 3.0:
            bad.append(f"error at fire {m['err_at_fire']:.2f} deg (<= 3)")
        if not m["gear_hit"]:
            bad.append("gear missed the ceiling")
        if m["max_err_late"] > 5.0:
            bad.append(f"error from 0.5 s {m['max_err_late']:.2f} deg (<= 5)")
    elif m["max_err_late"] > 3.0:
        bad.append(f"error from 0.5 s {m['max_err_late']:.2f} deg (<= 3)")
    if m["max_cmd"] > CMD_BOUND + 1e-9:
        bad.append(f"|omega_cmd| {m['max_cmd']:.2f} rad/s (<= {CMD_BOUND})")
    if m["max_ref_angle"] > math.degrees(THETA_MAX) + 1e-9:
        bad.append(f"angle(Gamma, R) {m['max_ref_angle']:.2f} deg (<= 70)")
    if m["min_eq4_margin"] < 0.0:
        bad.append(f"eq. 4 margin {m['min_eq4_margin']:.3e} (>= 0)")
    if m["unmatched"]:
        bad.append(f"{m['unmatched']} applied commands the controller never output")
    return bad


# -- the masters ----------------------------------------------------------------------------

def bench(c, algorithm, order, work):
    """harpoon-bench on the shipped system with another algorithm and order."""
    with open(ROOT / "systems" / f"{c['name']}.toml", "rb") as f:
        base = tomllib.load(f)
    lines = [f"stop_time = {STOP}", f"step_size = {H}", f'algorithm = "{algorithm}"',
             "order = [" + ", ".join(f'"{u}"' for u in order) + "]",
             "connections = [" + ", ".join(f'"{a}.{x} -> {b}.{y}"'
                                           for a, x, b, y in connections()) + "]",
             "record = [" + ", ".join([f'"plant.{n}"' for n in PLANT_REC + PLANT_BOOL]
                                      + [f'"controller.{n}"' for n in CTL_REC + CTL_BOOL]) + "]"]
    for unit in base["unit"]:
        lines += ["[[unit]]", f'name = "{unit["name"]}"',
                  f'fmu = "{fmu("harpoon_" + unit["name"])}"', "[unit.start]"]
        for k, v in unit.get("start", {}).items():
            text = str(v).lower() if isinstance(v, bool) else repr(v)
            lines.append(f"{k} = {text}")
    path = Path(work) / f"{c['name']}-{algorithm}-{'-'.join(order)}.toml"
    path.write_text("\n".join(lines) + "\n")
    out = path.with_suffix("")
    subprocess.run([str(BENCH), "run", str(path), "--out", str(out), "--no-plots"],
                   check=True, capture_output=True, text=True)
    rec = Record()
    with open(out / "results.csv") as f:
        for row in csv.DictReader(f):
            values = {}
            for k, v in row.items():
                if k == "time":
                    continue
                unit, name = k.split(".", 1)
                values[name] = (v in ("1", "true")) if name in PLANT_BOOL + CTL_BOOL else float(v)
            rec.add(float(row["time"]), values)
    return rec


def _libcosim_record(ex, obs, slaves):
    """Reads the last values of every recorded variable (libcosimpy observer)."""
    values = {}
    for unit, reals, bools in (("plant", PLANT_REC, PLANT_BOOL), ("controller", CTL_REC, CTL_BOOL)):
        index, refs = slaves[unit]
        values.update(zip(reals, obs.last_real_values(index, [refs[n] for n in reals])))
        values.update(zip(bools, obs.last_boolean_values(index, [refs[n] for n in bools])))
    return values


def _libcosim_run(ex):
    from libcosimpy.CosimObserver import CosimObserver
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    slaves = {}
    for info in ex.slave_infos():
        name = info.name.decode()
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(info.index)}
        slaves[name] = (info.index, refs)
    rec = Record()
    # libcosim initializes at its first step; the values are those after each step, at
    # t = h, 2 h, ..., the stop time.
    for k in range(round(STOP / H)):
        ex.step(1)
        rec.add((k + 1) * H, _libcosim_record(ex, obs, slaves))
    return rec


def libcosim_api(c, work):
    """libcosim's fixed-step (Jacobi) algorithm built through libcosimpy's API."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    idx, refs, kinds = {}, {}, {}
    for unit in ("plant", "controller"):
        idx[unit] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu("harpoon_" + unit)),
                                                       instance_name=unit))
        refs[unit] = {v.name.decode(): v.reference for v in ex.slave_variables(idx[unit])}
        kinds[unit] = {v.name.decode(): v.type for v in ex.slave_variables(idx[unit])}
    for unit in ("plant", "controller"):
        for name, value in c[unit].items():
            if isinstance(value, bool):
                ex.boolean_initial_value(idx[unit], refs[unit][name], value)
            elif isinstance(value, int) and name in ("joint_type", "model_joint_type",
                                                     "mv_solver", "gov_iterations", "loop_delay"):
                ex.integer_initial_value(idx[unit], refs[unit][name], value)
            else:
                ex.real_initial_value(idx[unit], refs[unit][name], float(value))
    for a, x, b, y in connections():
        if x == "fire":
            ex.connect_boolean_variables(idx[a], refs[a][x], idx[b], refs[b][y])
        else:
            ex.connect_real_variables(idx[a], refs[a][x], idx[b], refs[b][y])
    return _libcosim_run(ex)


def libcosim_ssp(c, work):
    """libcosim loading the bench's SSP export (target/ssp/NAME.ssp) with its own step size."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    path = SSP_DIR / f"{c['name']}.ssp"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run scripts/build-fmus first")
    return _libcosim_run(CosimExecution.from_ssp_file(str(path)))


class _quiet_stdout:
    """Sends file descriptor 1 to /dev/null: the container's runtime prints its own log there."""

    def __enter__(self):
        sys.stdout.flush()
        self.saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)

    def __exit__(self, *exc):
        os.dup2(self.saved, 1)
        os.close(self.saved)


def container(c, work, sequential, order):
    """Both FMUs in an FMU container (fmucontainer, FMI 2.0), simulated by FMPy."""
    from fmpy import simulate_fmu
    d = Path(work) / f"container-{c['name']}-{'seq' if sequential else 'par'}-{'-'.join(order)}"
    d.mkdir(parents=True, exist_ok=True)
    for unit in order:
        shutil.copy(fmu("harpoon_" + unit), d / f"{unit}.fmu")
    rows = ["rule;from_fmu;from_port;to_fmu;to_port"]
    rows += [f"FMU;{u}.fmu;;;" for u in order]
    rows += [f"LINK;{a}.fmu;{x};{b}.fmu;{y}" for a, x, b, y in connections()]
    for unit in order:
        for name, value in c[unit].items():
            v = str(value).lower() if isinstance(value, bool) else repr(value)
            rows.append(f"START;{unit}.fmu;{name};{v};")
    outputs = [("plant", n) for n in PLANT_REC + PLANT_BOOL]
    outputs += [("controller", n) for n in CTL_REC + CTL_BOOL]
    rows += [f"OUTPUT;{u}.fmu;{n};;{u}_{n}" for u, n in outputs]
    (d / "flip.csv").write_text("\n".join(rows) + "\n")
    args = [str(Path(sys.executable).parent / "fmucontainer"), "-container", f"flip.csv:{H}",
            "-fmu-directory", str(d), "-no-auto-output", "-no-auto-input"]
    if sequential:
        args.append("-sequential")
    subprocess.run(args, check=True, capture_output=True, text=True, cwd=d)
    with _quiet_stdout():
        result = simulate_fmu(str(d / "flip.fmu"), start_time=0.0, stop_time=STOP,
                              step_size=H, output_interval=H,
                              output=[f"{u}_{n}" for u, n in outputs])
    rec = Record()
    for row in result:
        rec.add(float(row["time"]), {n: row[f"{u}_{n}"] for u, n in outputs})
    return rec


def _fmpy_slaves(c):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    out = {}
    for unit in ("plant", "controller"):
        path = str(fmu("harpoon_" + unit))
        md = read_model_description(path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=unit)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        refs = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        for name, value in c[unit].items():
            if types[name] == "Boolean":
                s.setBoolean([refs[name]], [bool(value)])
            elif types[name] == "Integer":
                s.setInteger([refs[name]], [int(value)])
            else:
                s.setReal([refs[name]], [float(value)])
        out[unit] = (s, refs)
    for s, _ in out.values():
        s.enterInitializationMode()
        s.exitInitializationMode()
    return out


def _fmpy_record(slaves):
    values = {}
    for unit, reals, bools in (("plant", PLANT_REC, PLANT_BOOL), ("controller", CTL_REC, CTL_BOOL)):
        s, refs = slaves[unit]
        values.update(zip(reals, s.getReal([refs[n] for n in reals])))
        values.update(zip(bools, s.getBoolean([refs[n] for n in bools])))
    return values


def _exchange(slaves, read_first):
    """Moves the connected values: all reads then all sets (`read_first`), or the attitude set
    into the controller before its command is read (feedthrough order)."""
    (p, pr), (ctl, cr) = slaves["plant"], slaves["controller"]
    if read_first:
        att = p.getReal([pr[n] for n in R])
        cmd, fire = ctl.getReal([cr[n] for n in CMD]), ctl.getBoolean([cr["fire"]])
        ctl.setReal([cr[n] for n in R], att)
    else:
        ctl.setReal([cr[n] for n in R], p.getReal([pr[n] for n in R]))
        cmd, fire = ctl.getReal([cr[n] for n in CMD]), ctl.getBoolean([cr["fire"]])
    p.setReal([pr[n] for n in CMD], cmd)
    p.setBoolean([pr["fire"]], fire)


def fmpy_loop(c, work, read_first):
    """A plain FMPy loop: feedthrough order, or outputs read right after doStep and inputs set
    after (`read_first`)."""
    slaves = _fmpy_slaves(c)
    rec = Record()
    n = round(STOP / H)
    for k in range(n + 1):
        _exchange(slaves, read_first)
        rec.add(k * H, _fmpy_record(slaves))
        if k == n:
            break
        for s, _ in slaves.values():
            s.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
    for s, _ in slaves.values():
        s.terminate()
        s.freeInstance()
    return rec


MASTERS = [
    ("bench feedthrough", lambda c, w: bench(c, "feedthrough", ("controller", "plant"), w)),
    ("bench parallel (Jacobi)", lambda c, w: bench(c, "parallel", ("controller", "plant"), w)),
    ("bench Gauss-Seidel, controller first",
     lambda c, w: bench(c, "gauss-seidel", ("controller", "plant"), w)),
    ("bench Gauss-Seidel, plant first",
     lambda c, w: bench(c, "gauss-seidel", ("plant", "controller"), w)),
    ("libcosim (libcosimpy API)", libcosim_api),
    ("libcosim (bench's .ssp)", libcosim_ssp),
    ("fmucontainer parallel, FMPy", lambda c, w: container(c, w, False, ("plant", "controller"))),
    ("fmucontainer sequential, controller first, FMPy",
     lambda c, w: container(c, w, True, ("controller", "plant"))),
    ("fmucontainer sequential, plant first, FMPy",
     lambda c, w: container(c, w, True, ("plant", "controller"))),
    ("FMPy loop, set then read", lambda c, w: fmpy_loop(c, w, False)),
    ("FMPy loop, read after doStep", lambda c, w: fmpy_loop(c, w, True)),
]


def run_all(work):
    """{(master, case): metrics} for every master and case."""
    results = {}
    for name in CASES:
        c = case(name)
        for master, run in MASTERS:
            results[(master, name)] = judge(c, run(c, work))
    return results


def fmt(x, digits):
    return "-" if x is None else f"{x:.{digits}f}"


def table(results):
    lines = [
        "| master | case | fire (s) | error at fire (deg) | gear hit | max error 0.5-1 s (deg) | "
        "max \\|omega_cmd\\| (rad/s) | loop delay found (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (master, name), m in results.items():
        lines.append(
            f"| {master} | {name} | {fmt(m['t_fire'], 3)} | {fmt(m['err_at_fire'], 2)} | "
            f"{'yes' if m['gear_hit'] else 'no'} | {m['max_err_late']:.2f} | "
            f"{m['max_cmd']:.1f} | {m['delay']:.3f} |")
    return "\n".join(lines)


def readme_table():
    text = README.read_text()
    if TABLE_BEGIN not in text or TABLE_END not in text:
        return None
    return text.split(TABLE_BEGIN, 1)[1].split(TABLE_END, 1)[0].strip()


def bless(new_table):
    text = README.read_text()
    head, rest = text.split(TABLE_BEGIN, 1)
    _, tail = rest.split(TABLE_END, 1)
    README.write_text(f"{head}{TABLE_BEGIN}\n{new_table}\n{TABLE_END}{tail}")


def main():
    with tempfile.TemporaryDirectory(prefix="harpoon-masters-") as work:
        results = run_all(work)
    t = table(results)
    print(t)
    failed = [(k, acceptance(case(k[1]), m)) for k, m in results.items()]
    failed = [(k, b) for k, b in failed if b]
    for (master, name), bad in failed:
        print(f"FAILS {master} / {name}: {'; '.join(bad)}", file=sys.stderr)
    if "--bless" in sys.argv[1:]:
        bless(t)
        print(f"wrote the table into {README}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
