//! The controller FMU through its exported FMI 3.0 functions: every function of the ABI
//! exported; samples equal to FMI 2.0's bit for bit; FMU states; two instances on two threads;
//! and the 180 deg flip of both FMUs through FMI 3.0 equal to the same loop through FMI 2.0 bit
//! for bit (both shared libraries loaded in-process: one test binary cannot link both crates,
//! whose exported symbols have the same names).

use harpoon_controller::fmi3_exports::FUNCTIONS;
use harpoon_controller::ControllerFmu;
use harpoon_fmi::fmi2::abi::{Fmi2Functions, Fmi2Status};
use harpoon_fmi::fmi3::abi::*;
use harpoon_fmi_testing::{fmi2, fmi3};
use std::path::PathBuf;

const R: [&str; 9] = [
    "R_11", "R_12", "R_13", "R_21", "R_22", "R_23", "R_31", "R_32", "R_33",
];
const CMD: [&str; 3] = ["omega_cmd_x", "omega_cmd_y", "omega_cmd_z"];
const RATE: [&str; 3] = ["omega_b_x", "omega_b_y", "omega_b_z"];

fn vr(name: &str) -> u32 {
    harpoon_controller::INFO
        .variable_by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

fn vrs(names: &[&str]) -> Vec<u32> {
    names.iter().map(|n| vr(n)).collect()
}

fn token() -> &'static str {
    harpoon_fmi::fmi3::xml::instantiation_token::<ControllerFmu>()
}

fn armed() -> fmi3::Slave {
    let s = fmi3::Slave::instantiate(FUNCTIONS, "controller", token(), false).unwrap();
    assert_eq!(s.set_boolean(&[vr("arm")], &[true]), Fmi3Status::Ok);
    s.initialize();
    s
}

/// `target/<profile>/`, where cargo put this crate's shared library (and the plant's, when it
/// was built: `scripts/build-fmus`, or a build of the workspace).
fn target_profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent()
        .and_then(|deps| deps.parent())
        .expect("target directory")
        .to_path_buf()
}

/// A prerequisite is missing: skip with the reason, or fail when `HARPOON_REQUIRE_ALL=1`.
fn skip(reason: &str) {
    if std::env::var_os("HARPOON_REQUIRE_ALL").is_some_and(|v| v == "1") {
        panic!("required prerequisite missing (HARPOON_REQUIRE_ALL=1): {reason}");
    }
    println!("SKIPPED: {reason}");
}

/// An FMU's shared library with both standards' tables resolved from it.
struct Library {
    _lib: libloading::Library,
    fmi2: Fmi2Functions,
    fmi3: Fmi3Functions,
}

fn load(path: &std::path::Path) -> Library {
    // SAFETY: one of this workspace's FMU libraries; it runs no initialisers beyond Rust's std.
    let lib = unsafe { libloading::Library::new(path) }
        .unwrap_or_else(|e| panic!("dlopen {}: {e}", path.display()));
    let lookup = |name: &'static str| {
        // SAFETY: only the address is read.
        unsafe { lib.get::<*const std::ffi::c_void>(name.as_bytes()) }
            .map(|symbol| *symbol)
            .map_err(|e| format!("{name}: {e}"))
    };
    // SAFETY: the library exports these functions with the header's signatures (its own
    // `FUNCTIONS` tables compile only so); `Fmi2Status`/`Fmi3Status` are the FMUs' return
    // types, and the library stays loaded as long as the tables (`_lib` is dropped with them).
    let (fmi2, fmi3, _other) = unsafe {
        (
            Fmi2Functions::<Fmi2Status>::resolve(lookup, |n| n.to_string()).unwrap(),
            Fmi3Functions::<Fmi3Status>::resolve(lookup, |n| n.to_string()).unwrap(),
            Fmi3OtherFunctions::<Fmi3StatusRaw>::resolve(lookup, |n| n.to_string()).unwrap(),
        )
    };
    Library {
        _lib: lib,
        fmi2,
        fmi3,
    }
}

#[test]
fn every_function_of_the_abi_is_exported_by_the_shared_library() {
    let lib = load(&target_profile_dir().join("libharpoon_controller.so"));
    // SAFETY: fmi3GetVersion takes nothing and returns a static string.
    let version = unsafe { std::ffi::CStr::from_ptr((lib.fmi3.get_version)()) };
    assert_eq!(version, c"3.0");
}

/// The standard-neutral steps of a closed loop: set the attitude (and rate) into the
/// controller, read its command and fire latch, set them into the plant, step both.
trait Unit {
    fn set_reals(&self, vrs: &[u32], values: &[f64]);
    fn reals(&self, vrs: &[u32]) -> Vec<f64>;
    fn set_bools(&self, vrs: &[u32], values: &[bool]);
    fn bools(&self, vrs: &[u32]) -> Vec<bool>;
    fn step(&self, t: f64, h: f64);
}

impl Unit for fmi2::Slave {
    fn set_reals(&self, vrs: &[u32], values: &[f64]) {
        assert_eq!(self.set_real(vrs, values), Fmi2Status::Ok);
    }
    fn reals(&self, vrs: &[u32]) -> Vec<f64> {
        self.get_real(vrs).unwrap()
    }
    fn set_bools(&self, vrs: &[u32], values: &[bool]) {
        assert_eq!(self.set_boolean(vrs, values), Fmi2Status::Ok);
    }
    fn bools(&self, vrs: &[u32]) -> Vec<bool> {
        self.get_boolean(vrs).unwrap()
    }
    fn step(&self, t: f64, h: f64) {
        assert_eq!(self.do_step(t, h), Fmi2Status::Ok, "{:?}", self.take_log());
    }
}

impl Unit for fmi3::Slave {
    fn set_reals(&self, vrs: &[u32], values: &[f64]) {
        assert_eq!(self.set_float64(vrs, values), Fmi3Status::Ok);
    }
    fn reals(&self, vrs: &[u32]) -> Vec<f64> {
        self.get_float64(vrs).unwrap()
    }
    fn set_bools(&self, vrs: &[u32], values: &[bool]) {
        assert_eq!(self.set_boolean(vrs, values), Fmi3Status::Ok);
    }
    fn bools(&self, vrs: &[u32]) -> Vec<bool> {
        self.get_boolean(vrs).unwrap()
    }
    fn step(&self, t: f64, h: f64) {
        let out = fmi3::Slave::step(self, t, h);
        assert_eq!(out.status, Fmi3Status::Ok, "{:?}", self.take_log());
        assert_eq!(out.last_successful_time, t + h);
    }
}

/// The flip180 system's loop (bench `feedthrough`, controller first: set-then-read): 1 s at
/// 5 ms, steps from k h to (k + 1) h as the bench takes them. Returns every exchanged and
/// recorded value's bits per communication point.
fn flip(plant: &dyn Unit, ctl: &dyn Unit, pv: &dyn Fn(&str) -> u32) -> Vec<Vec<u64>> {
    let h = 0.005;
    let p = |names: &[&str]| names.iter().map(|n| pv(n)).collect::<Vec<_>>();
    let record = p(&[
        "pitch_planar",
        "theta",
        "L_y",
        "energy",
        "t_fired",
        "cmd_applied_y",
    ]);
    let mut rows = Vec::new();
    for k in 0..=200u32 {
        let attitude = plant.reals(&p(&R));
        let rate = plant.reals(&p(&RATE));
        ctl.set_reals(&vrs(&R), &attitude);
        ctl.set_reals(&vrs(&RATE), &rate);
        let cmd = ctl.reals(&vrs(&CMD));
        let fire = ctl.bools(&[vr("fire")]);
        plant.set_reals(&p(&CMD), &cmd);
        plant.set_bools(&[pv("fire")], &fire);
        let mut row: Vec<f64> = [attitude, rate, cmd, plant.reals(&record)].concat();
        row.push(f64::from(u8::from(fire[0])));
        row.extend(ctl.reals(&vrs(&["theta_err", "alpha", "u_y"])));
        rows.push(row.iter().map(|x| x.to_bits()).collect());
        if k == 200 {
            break;
        }
        let t = f64::from(k) * h;
        let step = f64::from(k + 1) * h - t;
        ctl.step(t, step);
        plant.step(t, step);
    }
    rows
}

#[test]
fn the_fmi3_flip_equals_the_fmi2_flip_bit_for_bit() {
    let dir = target_profile_dir();
    let plant_so = dir.join("libharpoon_plant.so");
    if !plant_so.is_file() {
        return skip(&format!(
            "{} not built (cargo build --release -p harpoon-plant, or scripts/build-fmus)",
            plant_so.display()
        ));
    }
    let plant_lib = load(&plant_so);
    let ctl_lib = load(&dir.join("libharpoon_controller.so"));
    // The plant's value references, from its own modelDescription in this test's build (the
    // plant crate is not linked here: same-named symbols).
    let plant_xml = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../modelDescription/fmi3/harpoon_plant.xml"),
    )
    .unwrap();
    let plant_vars = harpoon_fmi_testing::model_descriptions::fmi3_variables(&plant_xml).unwrap();
    let pv = |name: &str| plant_vars[name].value_reference;
    let token_of = |xml: &str, attribute: &str| {
        let at = xml.find(&format!("{attribute}=\"")).unwrap() + attribute.len() + 2;
        xml[at..at + xml[at..].find('"').unwrap()].to_string()
    };
    let plant_token = token_of(&plant_xml, "instantiationToken");
    let plant_guid = token_of(
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../modelDescription/harpoon_plant.xml"),
        )
        .unwrap(),
        "guid",
    );
    let ctl_guid = harpoon_fmi::fmi2::xml::guid::<ControllerFmu>();
    if fmi3::Slave::instantiate(plant_lib.fmi3, "plant", &plant_token, false).is_none() {
        return skip(&format!(
            "{} is older than modelDescription/fmi3/harpoon_plant.xml (rebuild the plant)",
            plant_so.display()
        ));
    }

    let run3 = || {
        let plant =
            fmi3::Slave::instantiate(plant_lib.fmi3, "plant", &plant_token, false).expect("plant");
        let ctl = fmi3::Slave::instantiate(ctl_lib.fmi3, "controller", token(), false).unwrap();
        plant.set_float64(&[pv("h_max")], &[0.001]);
        plant.set_int32(&[pv("joint_type")], &[1]);
        ctl.set_boolean(&[vr("arm")], &[true]);
        ctl.set_float64(&vrs(&["h", "pitch_d"]), &[0.005, std::f64::consts::PI]);
        plant.initialize();
        ctl.initialize();
        flip(&plant, &ctl, &pv)
    };
    let run2 = || {
        let plant =
            fmi2::Slave::instantiate(plant_lib.fmi2, "plant", &plant_guid, false).expect("plant");
        let ctl = fmi2::Slave::instantiate(ctl_lib.fmi2, "controller", ctl_guid, false).unwrap();
        plant.set_real(&[pv("h_max")], &[0.001]);
        plant.set_integer(&[pv("joint_type")], &[1]);
        ctl.set_boolean(&[vr("arm")], &[true]);
        ctl.set_real(&vrs(&["h", "pitch_d"]), &[0.005, std::f64::consts::PI]);
        plant.initialize();
        ctl.initialize();
        flip(&plant, &ctl, &pv)
    };
    let three = run3();
    let two = run2();
    assert_eq!(three.len(), 201);
    // The flip flew: the gear fired (fire follows attitude, rate, command and the 6 recorded).
    let fire = R.len() + RATE.len() + CMD.len() + 6;
    assert!(three.iter().any(|row| f64::from_bits(row[fire]) == 1.0));
    for (k, (a, b)) in three.iter().zip(&two).enumerate() {
        assert_eq!(a, b, "communication point {k}");
    }
}

const H: f64 = 0.005;

/// A steadily tilting attitude at sample `k`.
fn feed(k: u32) -> [f64; 9] {
    let a = 0.01 * f64::from(k);
    [a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos()]
}

/// Samples `from..from + n` through FMI 3.0: the command's bits at each.
fn run3(s: &fmi3::Slave, from: u32, n: u32) -> Vec<Vec<u64>> {
    (from..from + n)
        .map(|k| {
            s.set_reals(&vrs(&R), &feed(k));
            let out = s.reals(&vrs(&CMD));
            Unit::step(s, f64::from(k) * H, H);
            out.iter().map(|x| x.to_bits()).collect()
        })
        .collect()
}

#[test]
fn samples_states_and_threads() {
    let h = H;
    // A controller alone, fed a steadily tilting attitude: FMI 3.0 equals FMI 2.0.
    let reference = run3(&armed(), 0, 40);
    let two = fmi2::Slave::instantiate(
        harpoon_controller::fmi2_exports::FUNCTIONS,
        "c2",
        harpoon_fmi::fmi2::xml::guid::<ControllerFmu>(),
        false,
    )
    .unwrap();
    two.set_boolean(&[vr("arm")], &[true]);
    two.initialize();
    let via2: Vec<Vec<u64>> = (0..40)
        .map(|k| {
            two.set_reals(&vrs(&R), &feed(k));
            let out = two.reals(&vrs(&CMD));
            Unit::step(&two, f64::from(k) * h, h);
            out.iter().map(|x| x.to_bits()).collect()
        })
        .collect();
    assert_eq!(via2, reference);
    // States: saved at 20, serialized, restored into a new instance.
    let s = armed();
    run3(&s, 0, 20);
    let mut state = s.get_state().unwrap();
    let bytes = s.serialize(state).unwrap();
    assert_eq!(s.free_state(&mut state), Fmi3Status::Ok);
    let fresh = fmi3::Slave::instantiate(FUNCTIONS, "fresh", token(), false).unwrap();
    let mut copy = fresh.deserialize(&bytes).unwrap();
    assert_eq!(fresh.set_state(copy), Fmi3Status::Ok);
    assert_eq!(run3(&fresh, 20, 20), reference[20..]);
    assert_eq!(fresh.free_state(&mut copy), Fmi3Status::Ok);
    // Two threads.
    let threads: Vec<_> = (0..2)
        .map(|_| std::thread::spawn(move || run3(&armed(), 0, 40)))
        .collect();
    for t in threads {
        assert_eq!(t.join().unwrap(), reference);
    }
}
