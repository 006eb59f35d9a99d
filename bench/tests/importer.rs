//! The importer against the C test FMU: all four types, logger, FMU states, lifetimes.

mod common;

use harpoon_bench::fmi2::model_description::{Causality, VariableType};
use harpoon_bench::fmi2::{Fmi2Status, ImportedFmu, Instance, StepStatus};
use harpoon_bench::Error;

fn ready(fmu: &ImportedFmu, name: &str) -> Instance {
    let mut i = fmu.instantiate(name, true).unwrap();
    i.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i
}

#[test]
fn model_description_keeps_everything_and_ignores_unknowns() {
    let fmu = ImportedFmu::open(common::test_fmu()).unwrap();
    let md = fmu.model_description();
    assert_eq!(md.guid, common::GUID);
    let cs = md.co_simulation.as_ref().unwrap();
    assert_eq!(cs.model_identifier, "test_fmu");
    assert!(cs.can_get_and_set_fmu_state && cs.can_serialize_fmu_state);
    assert_eq!(cs.source_files, vec!["test_fmu.c"]);
    assert_eq!(md.model_variables.len(), 15);
    let x = md.variable("x").unwrap();
    assert_eq!(x.attributes.unit.as_deref(), Some("m"));
    assert_eq!(x.causality, Causality::Output);
    assert_eq!(
        md.variable("counter").unwrap().kind(),
        VariableType::Integer
    );
    assert_eq!(
        md.variable("label").unwrap().attributes.start.as_deref(),
        Some("hello")
    );
    assert_eq!(md.units[0].display_units[0].factor, 1000.0);
    assert_eq!(md.type_definitions[0].attributes.items.len(), 2);
    assert_eq!(md.default_experiment.as_ref().unwrap().step_size, Some(0.1));
    assert_eq!(md.model_structure.outputs[1].dependencies, Some(vec![2]));
    assert_eq!(md.log_categories.len(), 3);
}

#[test]
fn get_and_set_all_four_types_with_length_checks() {
    let fmu = ImportedFmu::open(common::test_fmu()).unwrap();
    let mut i = ready(&fmu, "types");
    i.set_real(&[1, 2], &[2.0, 3.0]).unwrap();
    let mut y = [0.0];
    i.get_real(&[3], &mut y).unwrap();
    assert_eq!(y[0], 6.0);
    i.set_integer(&[11], &[4]).unwrap();
    i.set_boolean(&[21], &[true]).unwrap();
    i.set_string(&[30], &["abc"]).unwrap();
    assert_eq!(i.do_step(0.0, 0.5, true).unwrap(), StepStatus::Completed);
    let mut x = [0.0];
    i.get_real(&[0], &mut x).unwrap();
    assert_eq!(x[0], 3.0);
    let mut n = [0];
    i.get_integer(&[10], &mut n).unwrap();
    assert_eq!(n[0], 5);
    let mut b = [false; 2];
    i.get_boolean(&[20, 22], &mut b).unwrap();
    assert_eq!(b, [false, true]);
    assert_eq!(i.get_string(&[30, 31]).unwrap(), vec!["abc", "abc:5"]);
    // Length checks before any FFI call.
    let mut two = [0.0; 2];
    assert!(matches!(
        i.get_real(&[0], &mut two),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        i.set_integer(&[11, 11], &[1]),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        i.set_boolean(&[21], &[]),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        i.set_string(&[30], &["a", "b"]),
        Err(Error::LengthMismatch { .. })
    ));
    // A bad value reference is an fmi2Error with the FMU's message.
    let err = i.get_real(&[99], &mut x).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("fmi2GetReal returned fmi2Error") && text.contains("bad value reference"),
        "{text}"
    );
    i.terminate().unwrap();
}

#[test]
fn logger_routes_messages_per_instance_with_status_and_category() {
    let fmu = ImportedFmu::open(common::test_fmu()).unwrap();
    let mut a = ready(&fmu, "alpha");
    let mut b = ready(&fmu, "beta");
    a.do_step(0.0, 0.1, true).unwrap();
    let ra = a.take_log_records();
    let rb = b.take_log_records();
    assert!(ra.iter().any(|r| r.instance == "alpha"
        && r.category == "logEvents"
        && r.message == "instantiated alpha"));
    assert!(ra.iter().any(|r| r.category == "logAll"
        && r.message == "fmi2DoStep done (alpha)"
        && r.status == Fmi2Status::Ok));
    assert!(rb.iter().all(|r| r.instance == "beta"));
    assert!(!rb.iter().any(|r| r.category == "logAll"));
    let _ = b.get_real(&[77], &mut [0.0]);
    let rb = b.take_log_records();
    assert!(rb
        .iter()
        .any(|r| r.status == Fmi2Status::Error && r.category == "logStatusError"));
}

#[test]
fn fmu_states_get_set_free_and_serialize() {
    let fmu = ImportedFmu::open(common::test_fmu()).unwrap();
    let mut i = ready(&fmu, "state");
    i.set_real(&[1], &[1.0]).unwrap();
    i.do_step(0.0, 0.1, false).unwrap();
    let s = i.get_state().unwrap();
    let bytes = i.serialize_state(&s).unwrap();
    i.do_step(0.1, 0.1, false).unwrap();
    let mut x = [0.0];
    i.get_real(&[0], &mut x).unwrap();
    assert!((x[0] - 0.2).abs() < 1e-15);
    i.set_state(&s).unwrap();
    i.get_real(&[0], &mut x).unwrap();
    assert!((x[0] - 0.1).abs() < 1e-15);
    i.free_state(s).unwrap();
    // Deserialized into a second instance.
    let mut j = ready(&fmu, "copy");
    let t = j.deserialize_state(&bytes).unwrap();
    j.set_state(&t).unwrap();
    j.get_real(&[0], &mut x).unwrap();
    assert!((x[0] - 0.1).abs() < 1e-15);
    // A handle of one instance is refused by another.
    assert!(i.set_state(&t).is_err());
    assert!(j.deserialize_state(&[1, 2, 3]).is_err());
    // States left unfreed are freed with the instance (no leak, no crash).
    let _kept = j.get_state().unwrap();
}

#[test]
fn instances_keep_the_library_alive_and_move_between_threads() {
    let path = common::test_fmu();
    let fmu = ImportedFmu::open(&path).unwrap();
    let dir = fmu.extracted_dir().to_path_buf();
    let mut inst = ready(&fmu, "alive");
    drop(fmu);
    assert!(
        dir.is_dir(),
        "extracted directory must live as long as an instance"
    );
    let handle = std::thread::spawn(move || {
        inst.set_real(&[1], &[2.0]).unwrap();
        inst.do_step(0.0, 0.5, true).unwrap();
        let mut x = [0.0];
        inst.get_real(&[0], &mut x).unwrap();
        x[0]
    });
    assert_eq!(handle.join().unwrap(), 1.0);
    assert!(
        !dir.exists(),
        "extracted directory removed once the last instance dropped"
    );
}

#[test]
fn discard_reports_terminated_and_last_successful_time() {
    let fmu = ImportedFmu::open(common::test_fmu()).unwrap();
    let mut i = fmu.instantiate("discard", false).unwrap();
    i.setup_experiment(None, 0.0, None).unwrap();
    i.set_real(&[4], &[0.25]).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    assert_eq!(i.do_step(0.0, 0.1, true).unwrap(), StepStatus::Completed);
    assert_eq!(i.do_step(0.1, 0.1, true).unwrap(), StepStatus::Completed);
    assert_eq!(
        i.do_step(0.2, 0.1, true).unwrap(),
        StepStatus::Discarded {
            terminated: true,
            last_successful_time: Some(0.2)
        }
    );
}

#[test]
fn guid_mismatch_is_a_clear_error() {
    let fmu = ImportedFmu::open(common::test_fmu()).unwrap();
    let err = fmu
        .instantiate_with_guid("g", "{wrong}", false)
        .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("returned NULL") && text.contains("GUID mismatch"),
        "{text}"
    );
    assert_eq!(err.exit_code(), 5);
}

#[test]
fn thread_safety_markers() {
    fn send<T: Send>() {}
    fn send_sync<T: Send + Sync>() {}
    send::<Instance>();
    send::<harpoon_bench::unit::FmuUnit>();
    send_sync::<ImportedFmu>();
}
