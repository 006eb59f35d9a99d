//! Paced runs of the master (a unit that reports `paced_time`, as the HIL unit does), on test
//! doubles: the other units step by the pacing unit's true intervals, the communication points
//! are its times, no unit is given a stop time, Gauss-Seidel needs the pacing unit first; runs
//! without a pacing unit keep their fixed steps.

use harpoon_bench::fmi2::model_description::{Causality, VariableType};
use harpoon_bench::fmi2::StepStatus;
use harpoon_bench::master::{Algorithm, CoSimMaster, Connection, Experiment, Observer};
use harpoon_bench::unit::{SimulationUnit, UnitVariable};
use harpoon_bench::Result;
use std::sync::{Arc, Mutex};

/// What a test unit saw: its `setup` stop time and every `do_step(t, h)` with its input.
#[derive(Debug, Default)]
struct Seen {
    stop: Option<Option<f64>>,
    steps: Vec<(f64, f64, f64)>,
}

/// A test unit's record, shared with the test.
type Shared = Arc<Mutex<Seen>>;

/// A unit with input `u` (vr 0) and output `y` (vr 1) = its time; paced by `times` if given.
struct Unit {
    name: String,
    vars: Vec<UnitVariable>,
    times: Option<Vec<f64>>,
    now: f64,
    u: f64,
    seen: Shared,
}

fn unit(name: &str, times: Option<Vec<f64>>) -> (Box<dyn SimulationUnit>, Shared) {
    let var = |n: &str, vr, causality| UnitVariable {
        name: n.into(),
        vr,
        kind: VariableType::Real,
        causality,
        feedthrough: Vec::new(),
        unit: None,
    };
    let seen = Arc::new(Mutex::new(Seen::default()));
    let u = Unit {
        name: name.into(),
        vars: vec![
            var("u", 0, Causality::Input),
            var("y", 1, Causality::Output),
        ],
        times,
        now: 0.0,
        u: f64::NAN,
        seen: seen.clone(),
    };
    (Box::new(u), seen)
}

impl SimulationUnit for Unit {
    fn name(&self) -> &str {
        &self.name
    }
    fn variables(&self) -> &[UnitVariable] {
        &self.vars
    }
    fn setup(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<()> {
        self.now = start_time;
        self.seen.lock().unwrap().stop = Some(stop_time);
        Ok(())
    }
    fn enter_initialization(&mut self) -> Result<()> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<()> {
        Ok(())
    }
    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepStatus> {
        self.seen.lock().unwrap().steps.push((t, dt, self.u));
        self.now = match &self.times {
            Some(times) => *times.iter().find(|&&x| x > t).unwrap_or(&(t + dt)),
            None => t + dt,
        };
        Ok(StepStatus::Completed)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        for (vr, v) in vrs.iter().zip(values.iter_mut()) {
            *v = if *vr == 1 { self.now } else { self.u };
        }
        Ok(())
    }
    fn set_real(&mut self, _vrs: &[u32], values: &[f64]) -> Result<()> {
        self.u = values[0];
        Ok(())
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> Result<()> {
        Ok(())
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> Result<()> {
        Ok(())
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> Result<()> {
        Ok(())
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<()> {
        Ok(())
    }
    fn get_string(&mut self, _: &[u32]) -> Result<Vec<String>> {
        Ok(Vec::new())
    }
    fn set_string(&mut self, _: &[u32], _: &[&str]) -> Result<()> {
        Ok(())
    }
    fn terminate(&mut self) -> Result<()> {
        Ok(())
    }
    fn paced_time(&self) -> Option<f64> {
        self.times.as_ref().map(|_| self.now)
    }
}

#[derive(Default)]
struct Times(Vec<f64>);

impl Observer for Times {
    fn observe(&mut self, t: f64, _: &mut [Box<dyn SimulationUnit>]) -> Result<()> {
        self.0.push(t);
        Ok(())
    }
}

/// Mocap times with lost frames (0.010, 0.025-0.035 missing) and a last pose past the stop: the
/// pacing of a HIL unit with `lost_frames = "wait"` (with `"hold"`, the default, it reports every
/// slot of the mocap grid instead, a lost one with the last pose held; the master is the same).
const POSES: [f64; 7] = [0.005, 0.015, 0.020, 0.040, 0.045, 0.050, 0.060];

fn experiment(algorithm: Algorithm, order: Vec<usize>) -> Experiment {
    Experiment {
        start_time: 0.0,
        stop_time: 0.052,
        step_size: 0.005,
        algorithm,
        order,
        rollback: false,
    }
}

/// Pacer (unit 0) -> follower (unit 1) input, follower -> pacer.
fn master(
    algorithm: Algorithm,
    order: Vec<usize>,
    paced: bool,
) -> Result<(CoSimMaster, Shared, Shared)> {
    let (p, ps) = unit("pacer", paced.then(|| POSES.to_vec()));
    let (f, fs) = unit("follower", None);
    let connections = [
        Connection {
            from: (0, 1),
            to: (1, 0),
        },
        Connection {
            from: (1, 1),
            to: (0, 0),
        },
    ];
    let m = CoSimMaster::new(vec![p, f], &connections, experiment(algorithm, order))?;
    Ok((m, ps, fs))
}

fn run(m: &mut CoSimMaster) -> Vec<f64> {
    m.setup().unwrap();
    m.initialize().unwrap();
    let mut times = Times::default();
    m.run(&mut [&mut times], &mut []).unwrap();
    times.0
}

#[test]
fn a_paced_run_steps_every_unit_by_the_pacing_units_true_intervals() {
    for algorithm in [Algorithm::Feedthrough, Algorithm::Parallel] {
        // The follower comes first in the unit list's order: the pacer still steps first.
        let (mut m, pacer, follower) = master(algorithm, vec![1, 0], true).unwrap();
        let times = run(&mut m);
        let want = [0.0, 0.005, 0.015, 0.020, 0.040, 0.045, 0.050, 0.060];
        assert_eq!(times, want, "{algorithm:?}");
        let f = follower.lock().unwrap();
        let p = pacer.lock().unwrap();
        assert_eq!((p.stop, f.stop), (Some(None), Some(None)));
        let steps: Vec<(f64, f64)> = f.steps.iter().map(|s| (s.0, s.1)).collect();
        for (k, (t, h)) in steps.iter().enumerate() {
            assert_eq!(*t, want[k]);
            assert!(
                (t + h - want[k + 1]).abs() < 1e-15,
                "{algorithm:?} step {k}: {t} + {h}"
            );
        }
        // The pacer is asked for the nominal step; the follower got each input as it was at
        // its step's start (exchanged at t).
        assert!(p.steps.iter().all(|s| s.1 == 0.005));
        for (k, s) in f.steps.iter().enumerate() {
            assert_eq!(s.2, want[k], "{algorithm:?} step {k}");
        }
    }
}

#[test]
fn gauss_seidel_needs_the_pacing_unit_first() {
    let err = master(Algorithm::GaussSeidel, vec![1, 0], true)
        .err()
        .expect("refused");
    assert!(err.to_string().contains("put it first in `order`"), "{err}");
    let (mut m, _, follower) = master(Algorithm::GaussSeidel, vec![0, 1], true).unwrap();
    let times = run(&mut m);
    assert_eq!(times.last(), Some(&0.060));
    // Gauss-Seidel: the follower pulls the pacer's output after the pacer's step (t + h).
    let f = follower.lock().unwrap();
    for (k, s) in f.steps.iter().enumerate() {
        assert_eq!(s.2, times[k + 1], "step {k}");
    }
}

#[test]
fn without_a_pacing_unit_the_steps_stay_fixed() {
    let (mut m, pacer, follower) = master(Algorithm::Feedthrough, vec![0, 1], false).unwrap();
    let times = run(&mut m);
    let want: Vec<f64> = (0..=10).map(|k| k as f64 * 0.005).chain([0.052]).collect();
    assert_eq!(times, want);
    assert_eq!(pacer.lock().unwrap().stop, Some(Some(0.052)));
    let f = follower.lock().unwrap();
    assert_eq!(f.steps.len(), 11);
    assert!((f.steps[10].1 - 0.002).abs() < 1e-12);
}
