//! The robot's rigid body by its Motive name: the session asks the emulator for the data
//! descriptions (`NAT_REQUEST_MODELDEF`) and takes the streaming id from them, in NatNet 3.x
//! and 4.x; a wrong name lists the names described, a name that disagrees with a given id is
//! refused.

use harpoon_hil::emu::{self, EmulatorConfig, EmulatorHandle};
use harpoon_hil::natnet::NatNetVersion;
use harpoon_hil::session::{HilSession, SessionConfig, SessionError};
use std::time::Duration;

fn start(version: NatNetVersion, id: i32) -> EmulatorHandle {
    emu::start(EmulatorConfig {
        natnet_version: version,
        rigid_body_id: id,
        max_runtime: Duration::from_secs(5),
        ..EmulatorConfig::default()
    })
    .expect("emulator starts on loopback")
}

fn connect(
    emu: &EmulatorHandle,
    version: NatNetVersion,
    name: &str,
    id: Option<i32>,
) -> Result<HilSession, SessionError> {
    let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
    cfg.requested_version = version;
    cfg.rigid_body_name = Some(name.into());
    if let Some(id) = id {
        cfg.rigid_body_id = id;
    }
    HilSession::connect(cfg)
}

const VERSIONS: [NatNetVersion; 3] = [
    NatNetVersion::V3_1,
    NatNetVersion::V4_0,
    NatNetVersion::V4_1,
];

#[test]
fn the_named_rigid_body_is_found_and_streamed_in_every_version() {
    for v in VERSIONS {
        // An id other than the default: only the descriptions can tell the session.
        let emu = start(v, 7);
        let mut s = connect(&emu, v, "Harpoon", None).unwrap_or_else(|e| panic!("{v}: {e}"));
        assert_eq!(s.described_rigid_bodies(), [("Harpoon".to_string(), 7)]);
        let pose = s.wait_pose().unwrap_or_else(|e| panic!("{v}: {e}"));
        assert!(
            (pose.position[2] - 1.6).abs() < 1e-5,
            "{v}: {:?}",
            pose.position
        );
        // The same id given explicitly agrees.
        let s2 = connect(&emu, v, "Harpoon", Some(7));
        assert!(s2.is_ok(), "{v}: {:?}", s2.err());
        drop((s, s2));
        let snap = emu.stop();
        assert!(
            snap.counts.natnet_descriptions >= 2,
            "{v}: {:?}",
            snap.counts
        );
    }
}

#[test]
fn a_wrong_name_lists_the_names_described() {
    let emu = start(NatNetVersion::V4_1, 1);
    let err = connect(&emu, NatNetVersion::V4_1, "harpoon", None)
        .err()
        .expect("a name Motive does not describe is refused");
    match &err {
        SessionError::RigidBodyNameUnknown { name, seen } => {
            assert_eq!(name, "harpoon");
            assert_eq!(seen, &[("Harpoon".to_string(), 1)]);
        }
        other => panic!("{other}"),
    }
    let text = err.to_string();
    assert!(
        text.contains("\"Harpoon\" (id 1)") && text.contains("case-sensitive"),
        "{text}"
    );
    emu.stop();
}

#[test]
fn a_name_and_an_id_that_disagree_are_refused() {
    let emu = start(NatNetVersion::V3_1, 3);
    let err = connect(&emu, NatNetVersion::V3_1, "Harpoon", Some(4))
        .err()
        .expect("disagreeing name and id are refused");
    assert!(
        matches!(
            err,
            SessionError::RigidBodyIdMismatch {
                described: 3,
                configured: 4,
                ..
            }
        ),
        "{err}"
    );
    emu.stop();
}
