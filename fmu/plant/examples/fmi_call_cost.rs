//! The FMI layer's cost per call without physics, for callgrind (BENCHMARKS.md): `N` rounds of
//! setting the 3 commands and reading the 9 `R_ij` through the exported functions of FMI 2.0
//! (`fmi2SetReal` + `fmi2GetReal`) or FMI 3.0 (`fmi3SetFloat64` + `fmi3GetFloat64`), after one
//! step. Instructions per round = the difference of two runs over the difference of their `N`.
//!
//! `cargo build --release -p harpoon-plant --example fmi_call_cost &&
//! valgrind --tool=callgrind target/release/examples/fmi_call_cost 20000 fmi2`

use harpoon_fmi::fmi2::abi::{Fmi2CallbackFunctions, Fmi2Status};
use harpoon_fmi::fmi3::abi::{Fmi3Status, FMI3_FALSE};
use harpoon_plant::{fmi2_exports, fmi3_exports, PlantFmu, INFO};
use std::hint::black_box;

fn vr(name: &str) -> u32 {
    INFO.variable_by_name(name)
        .expect("plant variable")
        .value_reference
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let standard = args.next().unwrap_or_else(|| "fmi2".into());
    let cmd = [vr("omega_cmd_x"), vr("omega_cmd_y"), vr("omega_cmd_z")];
    let r: Vec<u32> = [
        "R_11", "R_12", "R_13", "R_21", "R_22", "R_23", "R_31", "R_32", "R_33",
    ]
    .iter()
    .map(|n| vr(n))
    .collect();
    let mut out = [0.0; 9];
    match standard.as_str() {
        "fmi2" => {
            let f = fmi2_exports::FUNCTIONS;
            let guid =
                std::ffi::CString::new(harpoon_fmi::fmi2::xml::guid::<PlantFmu>()).expect("GUID");
            let callbacks = Fmi2CallbackFunctions {
                logger: None,
                allocate_memory: None,
                free_memory: None,
                step_finished: None,
                component_environment: std::ptr::null_mut(),
            };
            // SAFETY: valid strings, callbacks and arrays of the lengths announced; the instance
            // is used only while alive.
            unsafe {
                let c = (f.instantiate)(
                    c"cost".as_ptr(),
                    1,
                    guid.as_ptr(),
                    std::ptr::null(),
                    &callbacks,
                    0,
                    0,
                );
                assert!(!c.is_null());
                (f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0);
                (f.enter_initialization_mode)(c);
                (f.exit_initialization_mode)(c);
                assert_eq!((f.do_step)(c, 0.0, 0.005, 1), Fmi2Status::Ok);
                for _ in 0..n {
                    let command = [0.0, black_box(60.0), 0.0];
                    let s = (f.set_real)(c, cmd.as_ptr(), 3, command.as_ptr());
                    assert_eq!(s, Fmi2Status::Ok);
                    let s = (f.get_real)(c, r.as_ptr(), 9, out.as_mut_ptr());
                    assert_eq!(s, Fmi2Status::Ok);
                }
                (f.free_instance)(c);
            }
        }
        "fmi3" => {
            let f = fmi3_exports::FUNCTIONS;
            let token =
                std::ffi::CString::new(harpoon_fmi::fmi3::xml::instantiation_token::<PlantFmu>())
                    .expect("token");
            let (mut event, mut terminate, mut early, mut last) = (0, 0, 0, 0.0);
            // SAFETY: as above, for FMI 3.0.
            unsafe {
                let c = (f.instantiate_co_simulation)(
                    c"cost".as_ptr(),
                    token.as_ptr(),
                    std::ptr::null(),
                    FMI3_FALSE,
                    FMI3_FALSE,
                    FMI3_FALSE,
                    FMI3_FALSE,
                    std::ptr::null(),
                    0,
                    std::ptr::null_mut(),
                    None,
                    None,
                );
                assert!(!c.is_null());
                (f.enter_initialization_mode)(c, 0, 0.0, 0.0, 0, 0.0);
                (f.exit_initialization_mode)(c);
                let s = (f.do_step)(
                    c,
                    0.0,
                    0.005,
                    1,
                    &mut event,
                    &mut terminate,
                    &mut early,
                    &mut last,
                );
                assert_eq!(s, Fmi3Status::Ok);
                for _ in 0..n {
                    let command = [0.0, black_box(60.0), 0.0];
                    let s = (f.set_float64)(c, cmd.as_ptr(), 3, command.as_ptr(), 3);
                    assert_eq!(s, Fmi3Status::Ok);
                    let s = (f.get_float64)(c, r.as_ptr(), 9, out.as_mut_ptr(), 9);
                    assert_eq!(s, Fmi3Status::Ok);
                }
                (f.free_instance)(c);
            }
        }
        other => panic!("standard {other}: fmi2 or fmi3"),
    }
    black_box(out);
}
