//! Serialized FMU states that were not written by this plant, or were changed since: every one
//! is `fmi2Error` with a message naming what did not match, never a panic, never a state that
//! runs (issue 10, item 7). The byte layout is `harpoon_fmi::state_envelope`'s.

use harpoon_fmi::fmi2::abi::*;
use harpoon_fmi::state_envelope::{self, OVERHEAD};
use harpoon_fmi_testing::fmi2::Slave;
use serde_json::Value;

mod common;

use common::{guid, slave, vr};

/// An instance of `joint_type`, initialized and stepped `steps` times under a command.
fn running(joint_type: i32, steps: usize) -> Slave {
    let s = slave();
    assert_eq!(
        s.set_integer(&[vr("joint_type")], &[joint_type]),
        Fmi2Status::Ok
    );
    assert_eq!(
        s.set_real(&[vr("omega_b0_x"), vr("omega_b0_y")], &[0.4, 1.5]),
        Fmi2Status::Ok
    );
    s.initialize();
    for k in 0..steps {
        let t = k as f64 * 0.005;
        let cmd = [3.0, 60.0 * (20.0 * t).sin(), -2.0];
        let vrs = [vr("omega_cmd_x"), vr("omega_cmd_y"), vr("omega_cmd_z")];
        assert_eq!(s.set_real(&vrs, &cmd), Fmi2Status::Ok);
        assert_eq!(s.do_step(t, 0.005), Fmi2Status::Ok, "{:?}", s.take_log());
    }
    s
}

/// The serialized current state of `s`.
fn serialized(s: &Slave) -> Vec<u8> {
    let mut state = s.get_state().unwrap();
    let bytes = s.serialize(state).unwrap();
    assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
    bytes
}

/// Every Real output, as bits.
fn outputs(s: &Slave) -> Vec<u64> {
    let vrs: Vec<u32> = harpoon_plant::VARIABLES
        .iter()
        .filter(|v| {
            v.causality == harpoon_fmi::Causality::Output
                && v.accessor.base_type() == harpoon_fmi::variables::BaseType::Real
        })
        .map(|v| v.value_reference)
        .collect();
    s.get_real(&vrs)
        .unwrap()
        .iter()
        .map(|x| x.to_bits())
        .collect()
}

/// `bytes` must be refused by `s` with fmi2Error and one error message containing `needle`;
/// no panic, no state created.
fn refused(s: &Slave, bytes: &[u8], needle: &str, what: &str) {
    let result = s.deserialize(bytes);
    let log = s.take_log();
    assert_eq!(result, Err(Fmi2Status::Error), "{what}: {log:?}");
    assert!(
        log.iter().any(|r| r.status == Fmi2Status::Error
            && r.message.starts_with("fmi2DeSerializeFMUstate: ")
            && r.message.contains(needle)),
        "{what}: expected \"{needle}\" in {log:?}"
    );
    assert!(
        log.iter().all(|r| !r.message.contains("panic")),
        "{what}: {log:?}"
    );
}

/// Every byte position of a short state (the instantiated plant: parameters and inputs only)
/// and of a running one, changed once by `xor 0xff` and once by `+1`: refused every time, for
/// the reason the position implies (magic, version, else the checksum: a CRC-32 catches every
/// single-byte change, so no byte is a don't-care). Every truncation too. The instance goes on
/// unharmed, bit for bit as from the untouched state.
#[test]
fn every_byte_of_a_serialized_state_changed_once_is_refused() {
    let short = serialized(&slave());
    let s = running(1, 12);
    let full = serialized(&s);
    assert!(
        short.len() < full.len() && short.len() < 1000,
        "{}",
        short.len()
    );
    let mut checked = 0;
    for (name, bytes) in [("short", &short), ("running", &full)] {
        for i in 0..bytes.len() {
            for (change, op) in [("xor 0xff", 0u8), ("+1", 1u8)] {
                let mut b = bytes.clone();
                b[i] = if op == 0 {
                    b[i] ^ 0xff
                } else {
                    b[i].wrapping_add(1)
                };
                let needle = match i {
                    0..=7 => "bad magic",
                    8..=9 => "format version",
                    _ => "checksum mismatch: state corrupted",
                };
                refused(&s, &b, needle, &format!("{name} byte {i} {change}"));
                checked += 1;
            }
        }
        for n in 0..bytes.len() {
            let needle = if n == 0 {
                "size = 0"
            } else if n < OVERHEAD {
                "fewer than"
            } else {
                "checksum mismatch"
            };
            refused(&s, &bytes[..n], needle, &format!("{name} cut at {n}"));
        }
    }
    assert_eq!(checked, 2 * (short.len() + full.len()));
    // The instance is still stepping, and the untouched state still continues bit for bit.
    let mut state = s.deserialize(&full).unwrap();
    let expected = {
        assert_eq!(s.do_step(12.0 * 0.005, 0.005), Fmi2Status::Ok);
        outputs(&s)
    };
    assert_eq!(s.set_state(state), Fmi2Status::Ok, "{:?}", s.take_log());
    assert_eq!(s.do_step(12.0 * 0.005, 0.005), Fmi2Status::Ok);
    assert_eq!(outputs(&s), expected);
    assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
}

/// A revolute plant's state given to a spherical instance (and every other pair) is refused
/// at fmi2DeSerializeFMUstate, naming both joint types; so is fmi2SetFMUstate of a state taken
/// before `joint_type` changed.
#[test]
fn a_state_of_another_joint_type_is_refused() {
    for from in 0..3 {
        let bytes = serialized(&running(from, 3));
        for to in (0..3).filter(|t| *t != from) {
            let s = running(to, 0);
            refused(
                &s,
                &bytes,
                &format!("state for joint_type={from} given to an instance with joint_type={to}"),
                &format!("{from} -> {to}"),
            );
            // The instance steps on as its own kind.
            assert_eq!(s.do_step(0.0, 0.005), Fmi2Status::Ok);
        }
    }
    let s = slave();
    let mut state = s.get_state().unwrap();
    assert_eq!(s.set_integer(&[vr("joint_type")], &[2]), Fmi2Status::Ok);
    assert_eq!(s.set_state(state), Fmi2Status::Error);
    assert!(s.logged_error(
        "fmi2SetFMUstate: state for joint_type=1 given to an instance with joint_type=2"
    ));
    assert_eq!(s.setup(0.0), Fmi2Status::Ok);
    assert_eq!(s.enter_initialization_mode(), Fmi2Status::Ok);
    assert_eq!(s.get_integer(&[vr("joint_type")]), Ok(vec![2]), "unchanged");
    assert_eq!(s.set_integer(&[vr("joint_type")], &[1]), Fmi2Status::Ok);
    assert_eq!(s.set_state(state), Fmi2Status::Ok, "{:?}", s.take_log());
    assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
}

/// Re-wraps `bytes` after `edit` changed its payload (and optionally the envelope's kind and
/// GUID): a hand-built state with a valid checksum.
fn forged(bytes: &[u8], guid: &str, kind: Option<&str>, edit: impl FnOnce(&mut Value)) -> Vec<u8> {
    let e = state_envelope::decode(bytes).unwrap();
    let mut v: Value = serde_json::from_slice(e.payload).unwrap();
    edit(&mut v);
    let payload = serde_json::to_vec(&v).unwrap();
    state_envelope::encode(guid, kind.unwrap_or(e.kind), &payload).unwrap()
}

/// Hand-built states with a valid checksum but inconsistent content: every one refused with
/// the reason, never a panic (locked momenta in a revolute plant once reached
/// `expect("locked joint has its map")`), never run.
#[test]
fn hand_built_states_with_a_valid_checksum_are_checked() {
    let s = running(1, 5);
    let bytes = serialized(&s);
    let g = guid();
    // The untouched payload re-wrapped is accepted: the edits below are what is refused.
    let mut same = s.deserialize(&forged(&bytes, g, None, |_| {})).unwrap();
    assert_eq!(s.free_state(&mut same), Fmi2Status::Ok);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "another FMU's GUID",
            forged(
                &bytes,
                "{00000000-0000-0000-0000-000000000000}",
                None,
                |_| {},
            ),
            "serialized state is for GUID {00000000-0000-0000-0000-000000000000}, this FMU is",
        ),
        (
            "payload joint type differs from the envelope's",
            forged(&bytes, g, None, |v| {
                v["model"]["params"]["joint_type"] = "locked".into();
            }),
            "payload is for joint_type=0 but its envelope says joint_type=1",
        ),
        (
            "locked momenta in a revolute plant",
            forged(&bytes, g, None, |v| {
                v["model"]["state"]["momenta"] =
                    serde_json::json!({"Locked": {"p": [0.0, 1e-6, 0.0]}});
            }),
            "momenta of another joint type (locked) for a Revolute joint",
        ),
        (
            "spherical momenta in a revolute plant",
            forged(&bytes, g, None, |v| {
                v["model"]["state"]["momenta"] = serde_json::json!(
                    {"Spherical": {"p_b": [0.0, 1e-6, 0.0], "p_a": [0.0, 0.0, 0.0]}}
                );
            }),
            "momenta of another joint type (spherical) for a Revolute joint",
        ),
        (
            "R_b not orthonormal",
            forged(&bytes, g, None, |v| {
                v["model"]["state"]["r_b"][0] = 1.001.into();
            }),
            "not a proper rotation",
        ),
        (
            "R_a not the joint rotation",
            forged(&bytes, g, None, |v| {
                let theta = v["model"]["state"]["theta"].as_f64().unwrap();
                v["model"]["state"]["theta"] = (theta + 0.5).into();
            }),
            "away from the joint rotation",
        ),
        (
            "NaN (JSON null) momentum",
            forged(&bytes, g, None, |v| {
                v["model"]["state"]["momenta"]["Revolute"]["p_theta"] = Value::Null;
            }),
            "the serialized state is not valid",
        ),
        (
            "negative time",
            forged(&bytes, g, None, |v| {
                v["model"]["state"]["t"] = (-1.0).into();
            }),
            "time t = -1 must be finite and >= 0",
        ),
        (
            "torque beyond the servo",
            forged(&bytes, g, None, |v| {
                v["model"]["state"]["tau"] = serde_json::json!([0.0, 1.0, 0.0]);
            }),
            "motor torque",
        ),
        (
            "gear of another speed",
            forged(&bytes, g, None, |v| {
                v["model"]["state"]["gear"]["speed"] = 3.0.into();
            }),
            "gear of speed 3 m/s",
        ),
        (
            "invalid parameter",
            forged(&bytes, g, None, |v| {
                v["model"]["params"]["h_max"] = (-1.0).into();
            }),
            "invalid parameter h_max = -1.0",
        ),
        (
            "ill-conditioned parameters",
            forged(&bytes, g, None, |v| {
                v["model"]["params"]["j_app"] = serde_json::json!([1e-14, 1e-14, 1e-14]);
            }),
            "too ill-conditioned",
        ),
        (
            "stepping but not initialized",
            forged(&bytes, g, None, |v| {
                v["dirty"] = true.into();
            }),
            "in phase StepComplete but marked as not initialized",
        ),
        (
            "stepping without a plant",
            forged(&bytes, g, None, |v| {
                v["model"]["state"] = Value::Null;
            }),
            "in phase StepComplete but its model is not initialized",
        ),
        (
            "unknown field",
            forged(&bytes, g, None, |v| {
                v["model"]["params"]["m_bodyy"] = 1.0.into();
            }),
            "the serialized state is not valid",
        ),
    ];
    for (what, forged, needle) in &cases {
        refused(&s, forged, needle, what);
    }
    // None of it changed the instance.
    let mut state = s.deserialize(&bytes).unwrap();
    assert_eq!(s.set_state(state), Fmi2Status::Ok);
    assert_eq!(serialized(&s), bytes);
    assert_eq!(s.do_step(5.0 * 0.005, 0.005), Fmi2Status::Ok);
    assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
}
