//! FMI-call overhead per communication step of the plant FMU: a 5 ms `fmi2DoStep` (five 1 ms
//! internal LGVI steps) through the exported C functions, against `Plant::do_step` called
//! directly; and a typical master step (set the 3 commands, step, read the 9 attitude entries);
//! both also through the FMI 3.0 functions.
//!
//! `cargo bench -p harpoon-plant --bench fmi_overhead`

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use harpoon_dynamics::{Plant, PlantParams};
use harpoon_fmi::fmi2::abi::Fmi2Status;
use harpoon_fmi::fmi3::abi::Fmi3Status;
use harpoon_fmi_testing::fmi2::Slave;
use harpoon_plant::fmi2_exports::FUNCTIONS;
use harpoon_plant::fmi3_exports::FUNCTIONS as FUNCTIONS3;
use nalgebra::Vector3;
use std::time::Duration;

const H: f64 = 0.005;
const CMD: f64 = 60.0;

fn vr(name: &str) -> u32 {
    harpoon_plant::INFO
        .variable_by_name(name)
        .unwrap()
        .value_reference
}

fn slave() -> Slave {
    let s = Slave::instantiate(
        FUNCTIONS,
        "bench",
        harpoon_fmi::fmi2::xml::guid::<harpoon_plant::PlantFmu>(),
        false,
    )
    .unwrap();
    s.initialize();
    assert_eq!(s.set_real(&[vr("omega_cmd_y")], &[CMD]), Fmi2Status::Ok);
    s
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("plant_5ms_step");
    group
        .sample_size(40)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));

    group.bench_function("library_do_step", |b| {
        let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
        plant.set_command(Vector3::new(0.0, CMD, 0.0));
        b.iter(|| plant.do_step(black_box(H)).unwrap())
    });
    group.bench_function("fmi2DoStep", |b| {
        let s = slave();
        let mut t = 0.0;
        b.iter(|| {
            assert_eq!(s.do_step(t, black_box(H)), Fmi2Status::Ok);
            t += H;
        })
    });

    let r: Vec<u32> = [
        "R_11", "R_12", "R_13", "R_21", "R_22", "R_23", "R_31", "R_32", "R_33",
    ]
    .iter()
    .map(|n| vr(n))
    .collect();
    let cmd = [vr("omega_cmd_x"), vr("omega_cmd_y"), vr("omega_cmd_z")];
    group.bench_function("library_set_step_read", |b| {
        let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
        b.iter(|| {
            plant.set_command(Vector3::new(0.0, black_box(CMD), 0.0));
            plant.do_step(H).unwrap();
            black_box(plant.outputs().r)
        })
    });
    group.bench_function("fmi2_set_step_read", |b| {
        let s = slave();
        let mut t = 0.0;
        let mut out = [0.0; 9];
        // SAFETY: a live instance; the arrays hold the 3 and 9 elements announced.
        b.iter(|| unsafe {
            (FUNCTIONS.set_real)(s.c, cmd.as_ptr(), 3, [0.0, black_box(CMD), 0.0].as_ptr());
            (FUNCTIONS.do_step)(s.c, t, H, 1);
            (FUNCTIONS.get_real)(s.c, r.as_ptr(), 9, out.as_mut_ptr());
            t += H;
            black_box(out)
        })
    });
    group.bench_function("fmi3DoStep", |b| {
        let s = slave3();
        let mut t = 0.0;
        b.iter(|| {
            assert_eq!(s.do_step(t, black_box(H)), Fmi3Status::Ok);
            t += H;
        })
    });
    group.bench_function("fmi3_set_step_read", |b| {
        let s = slave3();
        let mut t = 0.0;
        let mut out = [0.0; 9];
        let (mut event, mut terminate, mut early, mut last) = (0, 0, 0, 0.0);
        // SAFETY: a live instance; the arrays hold the 3 and 9 elements announced, the step's
        // outputs are four distinct locals.
        b.iter(|| unsafe {
            (FUNCTIONS3.set_float64)(s.c, cmd.as_ptr(), 3, [0.0, black_box(CMD), 0.0].as_ptr(), 3);
            (FUNCTIONS3.do_step)(
                s.c,
                t,
                H,
                1,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            );
            (FUNCTIONS3.get_float64)(s.c, r.as_ptr(), 9, out.as_mut_ptr(), 9);
            t += H;
            black_box(out)
        })
    });
    group.finish();
}

fn slave3() -> harpoon_fmi_testing::fmi3::Slave {
    let s = harpoon_fmi_testing::fmi3::Slave::instantiate(
        FUNCTIONS3,
        "bench",
        harpoon_fmi::fmi3::xml::instantiation_token::<harpoon_plant::PlantFmu>(),
        false,
    )
    .unwrap();
    s.initialize();
    assert_eq!(s.set_float64(&[vr("omega_cmd_y")], &[CMD]), Fmi3Status::Ok);
    s
}

criterion_group!(benches, bench);
criterion_main!(benches);
