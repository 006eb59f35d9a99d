//! ns per internal LGVI step for each joint kind, and per Moser-Veselov solve for both solvers.
//! Run: `cargo bench -p harpoon-dynamics --bench plant`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use harpoon_dynamics::{JointKind, MoserVeselov, MvSolver, Plant, PlantParams};
use nalgebra::{Matrix3, Vector3};

fn plant_with(joint: JointKind) -> Plant {
    let mut p = PlantParams::harpoon_v2();
    p.joint_type = joint;
    p.omega_b0 = [0.5, 2.0, -0.3];
    p.theta_dot0 = 5.0;
    let mut plant = Plant::new(p).unwrap();
    plant.set_command(Vector3::new(0.0, 40.0, 0.0));
    plant
}

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("lgvi_step_1ms");
    for (name, joint) in [
        ("locked", JointKind::Locked),
        ("revolute", JointKind::Revolute),
        ("spherical", JointKind::Spherical),
    ] {
        let mut plant = plant_with(joint);
        g.bench_function(name, |b| {
            b.iter(|| {
                plant.do_step(black_box(1e-3)).unwrap();
            })
        });
    }
    g.finish();
}

fn moser_veselov(c: &mut Criterion) {
    let p = PlantParams::harpoon_v2();
    let mv = MoserVeselov::new(Matrix3::from_diagonal(&Vector3::from(p.j_body))).unwrap();
    let pi = Vector3::new(1e-5, 2e-5, -5e-6);
    let mut g = c.benchmark_group("moser_veselov_solve");
    for (name, solver) in [
        ("newton_rodrigues", MvSolver::NewtonRodrigues),
        ("hamiltonian_schur", MvSolver::HamiltonianSchur),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| mv.solve(black_box(1e-3), black_box(&pi), solver).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, steps, moser_veselov);
criterion_main!(benches);
