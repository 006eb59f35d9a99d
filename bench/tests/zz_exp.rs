use harpoon_bench::fit::tune::{self, Gains, TuneConditions};
use harpoon_control::ControllerParams;
use harpoon_dynamics::PlantParams;
const DEG: f64 = std::f64::consts::PI / 180.0;
fn perturbed() -> PlantParams {
    let mut p = PlantParams::harpoon_v2();
    for j in &mut p.j_body {
        *j *= 1.3;
    }
    p.m_app *= 0.8;
    p.servo_kv *= 2.0;
    p
}
fn fitted() -> PlantParams {
    let mut p = PlantParams::harpoon_v2();
    p.j_body = [
        9.96493828074645e-6,
        1.2288907170007957e-5,
        2.591593978741678e-6,
    ];
    p.m_app = 3.840079666941183e-3;
    p.servo_kv = 4.0008054318821666e-4;
    p
}
fn held_out(label: &str, truth: &PlantParams, p: &ControllerParams, ld: i32) {
    let cond = TuneConditions::default().flight(0.005);
    let mut ts = vec![];
    let mut acc = 0;
    let mut we: f64 = 0.0;
    for seed in 1000..1200u64 {
        let o = tune::fly(truth, p, ld, &cond, seed).unwrap();
        let t = o.t_fire.unwrap_or(9.0);
        if t <= 0.25 + 1e-9 && o.error_at_fire <= 3.0 * DEG {
            acc += 1;
        }
        if o.t_fire.is_some() {
            we = we.max(o.error_at_fire);
        }
        ts.push(t);
    }
    ts.sort_by(f64::total_cmp);
    println!(
        "  {label:28} truth held-out: acc {acc}/200 med {:.4} p90 {:.4} worst {:.4} werr {:.2}",
        ts[100],
        ts[180],
        ts[199],
        we / DEG
    );
}
#[test]
fn cands() {
    let fit = fitted();
    let d = 0.005143;
    let c = TuneConditions {
        noise: 0.10538 * DEG,
        frame_loss: 0.093,
        ..TuneConditions::default()
    };
    let mut a = Gains::defaults();
    a.rho = 0.25;
    a.k_r = [400.0; 3];
    a.k_omega = 39.2;
    a.gov_theta_max = 80.0 * DEG;
    a.servo_lead = false;
    a.fire_angle = 2.0 * DEG;
    a.fire_rate_max = 20.0;
    a.rate_gain = 0.6;
    a.loop_delay = -1;
    let mut b = a;
    b.rho = 0.3;
    b.k_r = [600.0; 3];
    b.k_omega = 1.96 * 600f64.sqrt();
    b.rate_gain = 1.0;
    let mut list = vec![];
    for (name, g) in [("A", a), ("B", b)] {
        for cd in [d, d - 0.0003] {
            let mut g = g;
            g.command_delay = cd;
            list.push((format!("{name} cd {:.2}", cd * 1e3), g));
        }
    }
    for (name, g) in &list {
        let params = g.apply(&c.base, &fit);
        let mut ts = vec![];
        let mut fails = 0;
        let mut by = 0;
        for (robot, dd) in c.robots(&fit, d) {
            for &seed in &c.seeds {
                let o = tune::fly(&robot, &params, g.loop_delay, &c.flight(dd), seed).unwrap();
                if !o.accepted(c.error_max, c.require_feasible) {
                    fails += 1;
                }
                let t = o.t_fire.unwrap_or(9.0);
                if t <= 0.25 + 1e-9 {
                    by += 1;
                }
                ts.push(t);
            }
        }
        ts.sort_by(f64::total_cmp);
        println!(
            "{name}: tuner-set fails {fails} by0.25 {by}/72 med {:.4} p90 {:.4} worst {:.4}",
            ts[36], ts[64], ts[71]
        );
        held_out(name, &perturbed(), &g.apply(&c.base, &fit), g.loop_delay);
    }
}
