//! The plant alone on the default "harpoon-v2" release: the joint is commanded through two
//! smooth full turns (a zero-angular-momentum turn of about -3.1 rad), the gear is fired at the
//! end, and the trajectory summary is printed. Writes `trajectory.csv` to the directory given as
//! the first argument (default `out/release`).
//!
//! Run: `cargo run --release -p harpoon-dynamics --example release [OUT_DIR]`.

use harpoon_dynamics::{Plant, PlantParams};
use nalgebra::Vector3;
use std::f64::consts::PI;
use std::io::Write;

/// Two full joint turns over 0.3 s: `theta_dot = 4 pi/T (1 - cos(2 pi t/T))`.
fn two_turns(t: f64) -> Vector3<f64> {
    let period = 0.3;
    let w = if t < period {
        4.0 * PI / period * (1.0 - (2.0 * PI * t / period).cos())
    } else {
        0.0
    };
    Vector3::new(0.0, w, 0.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "out/release".into());
    std::fs::create_dir_all(&out)?;
    let path = std::path::Path::new(&out).join("trajectory.csv");
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&path)?);
    writeln!(
        csv,
        "time,pitch_planar,theta,theta_dot,omega_b_y,p_z,L_norm,energy,tau_y"
    )?;
    let params = PlantParams::harpoon_v2();
    let mut plant = Plant::new(params.clone())?;
    let dt = 5e-3;
    let wall = std::time::Instant::now();
    let mut max_l = 0.0_f64;
    let mut max_orth = 0.0_f64;
    while plant.time() < 0.6 - 1e-9 {
        if plant.time() >= 0.36 - 1e-9 && !plant.gear().fired() {
            plant.fire();
        }
        plant.advance(dt, two_turns)?;
        let o = plant.outputs();
        max_l = max_l.max(plant.angular_momentum().norm());
        max_orth = max_orth.max(plant.r_body().orthogonality_error());
        writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{}",
            plant.time(),
            o.pitch_planar,
            o.theta,
            o.theta_dot,
            o.omega_b[1],
            o.p[2],
            plant.angular_momentum().norm(),
            o.energy,
            o.tau[1]
        )?;
    }
    csv.flush()?;
    let o = plant.outputs();
    println!(
        "harpoon-v2 release, plant alone (LGVI, h_max = {} s)",
        params.h_max
    );
    println!(
        "  two joint turns over 0.3 s, gear fired at 0.36 s, run to {:.2} s",
        plant.time()
    );
    println!(
        "  body pitch_planar   {:+.4} rad ({:+.1} deg)",
        o.pitch_planar,
        o.pitch_planar.to_degrees()
    );
    println!("  joint angle         {:+.4} rad", o.theta);
    println!("  body COM height     {:.4} m", o.p[2]);
    println!("  max |L|             {max_l:.2e} N m s (released with zero momentum)");
    println!("  max ||R^T R - I||   {max_orth:.2e}");
    match plant.gear().flight() {
        Some(f) => println!(
            "  gear                fired at {:.3} s, axis {:.1} deg from +Z, {}",
            f.t_fire,
            f.hit_angle.to_degrees(),
            match f.t_hit {
                Some(t) => format!("reaches the ceiling at {t:.3} s"),
                None => "does not reach the ceiling".into(),
            }
        ),
        None => println!("  gear                not fired"),
    }
    println!(
        "  {} internal steps in {:.1} ms wall; trajectory: {}",
        plant.steps(),
        wall.elapsed().as_secs_f64() * 1e3,
        path.display()
    );
    Ok(())
}
