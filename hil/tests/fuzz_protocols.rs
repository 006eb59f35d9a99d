//! Property tests (bounded case counts): the NatNet parser never panics and round-trips what the
//! writer writes; the link decoder rejects every corruption; the receive filter only passes
//! strictly newer sequence numbers.
//!
//! A long run: `HARPOON_FUZZ_CASES=100000 cargo test --release -p harpoon-hil --test fuzz_protocols`.

use harpoon_hil::link::{
    LinkFrame, Message, ReceiveFilter, RobotState, RobotStatus, StopReason, MAX_FRAME,
};
use harpoon_hil::natnet::{
    self, FrameContent, FrameOfData, FrameSuffix, LabeledMarker, MarkerSetData, NatNetVersion,
    RigidBody,
};
use proptest::prelude::*;

fn version() -> impl Strategy<Value = NatNetVersion> {
    prop_oneof![
        Just(NatNetVersion::V3_1),
        Just(NatNetVersion::new(3, 0, 0, 0)),
        Just(NatNetVersion::V4_0),
        Just(NatNetVersion::V4_1),
        Just(NatNetVersion::new(4, 2, 0, 0)),
    ]
}

fn f() -> impl Strategy<Value = f32> {
    -1.0e4f32..1.0e4
}

fn v3() -> impl Strategy<Value = [f32; 3]> {
    [f(), f(), f()]
}

fn rigid_body() -> impl Strategy<Value = RigidBody> {
    (any::<i32>(), v3(), [f(), f(), f(), f()], f(), any::<i16>()).prop_map(
        |(id, position, orientation_xyzw, mean_error, params)| RigidBody {
            id,
            position,
            orientation_xyzw,
            mean_error,
            params,
        },
    )
}

fn labeled() -> impl Strategy<Value = LabeledMarker> {
    (any::<i32>(), v3(), f(), any::<i16>(), f()).prop_map(
        |(id, position, size, params, residual)| LabeledMarker {
            id,
            position,
            size,
            params,
            residual,
        },
    )
}

fn suffix() -> impl Strategy<Value = FrameSuffix> {
    (
        any::<u32>(),
        any::<u32>(),
        -1e6f64..1e6,
        any::<u64>(),
        any::<u64>(),
        any::<u64>(),
        any::<u32>(),
        any::<u32>(),
        any::<i16>(),
    )
        .prop_map(|(a, b, t, c, d, e, p, q, params)| FrameSuffix {
            timecode: a,
            timecode_sub: b,
            timestamp: t,
            stamp_camera_mid_exposure: c,
            stamp_data_received: d,
            stamp_transmit: e,
            precision_timestamp_secs: p,
            precision_timestamp_frac: q,
            params,
        })
}

type Sets = Vec<(String, Vec<[f32; 3]>)>;

/// Frame number, marker sets, other markers, rigid bodies, labeled markers, suffix.
type Content = (
    i32,
    Sets,
    Vec<[f32; 3]>,
    Vec<RigidBody>,
    Vec<LabeledMarker>,
    FrameSuffix,
);

fn content() -> impl Strategy<Value = Content> {
    (
        any::<i32>(),
        prop::collection::vec(
            ("[A-Za-z0-9_ ]{0,12}", prop::collection::vec(v3(), 0..4)),
            0..3,
        ),
        prop::collection::vec(v3(), 0..4),
        prop::collection::vec(rigid_body(), 0..5),
        prop::collection::vec(labeled(), 0..4),
        suffix(),
    )
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        v3().prop_map(|omega_cmd| Message::Command { omega_cmd }),
        Just(Message::Arm),
        Just(Message::Release),
        Just(Message::Fire),
        Just(Message::Heartbeat),
        (0u8..5).prop_map(|r| Message::Stop {
            reason: [
                StopReason::Done,
                StopReason::Operator,
                StopReason::MocapStale,
                StopReason::LinkLost,
                StopReason::Abort
            ][r as usize]
        }),
        (
            0u8..4,
            any::<u8>(),
            any::<u32>(),
            f(),
            f(),
            f(),
            any::<u32>(),
            any::<u32>()
        )
            .prop_map(
                |(st, flags, seq, theta, theta_dot, tau, a, r)| Message::Status(RobotStatus {
                    state: [
                        RobotState::Idle,
                        RobotState::Armed,
                        RobotState::Flying,
                        RobotState::Stopped
                    ][st as usize],
                    flags,
                    last_accepted_seq: seq,
                    theta,
                    theta_dot,
                    tau,
                    rx_accepted: a,
                    rx_rejected: r,
                })
            ),
    ]
}

/// 256 cases per property, or `HARPOON_FUZZ_CASES` for a long run.
fn config() -> ProptestConfig {
    let cases =
        match std::env::var("HARPOON_FUZZ_CASES") {
            Ok(v) => v.parse().ok().filter(|&n: &u32| n > 0).unwrap_or_else(|| {
                panic!("HARPOON_FUZZ_CASES = {v:?}: expected a positive integer")
            }),
            Err(_) => 256,
        };
    ProptestConfig {
        cases,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn natnet_parser_never_panics_on_random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..600), v in version()) {
        let _ = FrameOfData::parse_datagram(&bytes, v);
        let _ = FrameOfData::parse_payload(&bytes, v);
        let _ = natnet::ServerInfo::parse_payload(&bytes);
        let _ = natnet::ConnectRequest::parse_payload(&bytes);
        if let Ok(f) = FrameOfData::parse_payload(&bytes, v) {
            // Iterating a validated frame is bounded and yields what the counts say.
            prop_assert_eq!(f.rigid_bodies().count(), f.rigid_body_count());
            prop_assert_eq!(f.marker_sets().count(), f.marker_set_count());
            prop_assert_eq!(f.skeletons().count(), f.skeleton_count());
            prop_assert_eq!(f.labeled_markers().count(), f.labeled_marker_count());
        }
    }

    #[test]
    fn natnet_frames_round_trip((frame_number, sets, others, bodies, labeled, suffix) in content(), v in version()) {
        let set_refs: Vec<MarkerSetData<'_>> = sets
            .iter()
            .map(|(name, m)| MarkerSetData { name, markers: m })
            .collect();
        let content = FrameContent {
            frame_number,
            marker_sets: &set_refs,
            other_markers: &others,
            rigid_bodies: &bodies,
            labeled_markers: &labeled,
            suffix,
        };
        let mut buf = vec![0u8; natnet::MAX_PACKET_SIZE];
        let n = natnet::write_frame_of_data(&mut buf, v, &content).unwrap();
        let f = FrameOfData::parse_datagram(&buf[..n], v).unwrap();
        prop_assert_eq!(f.frame_number, frame_number);
        prop_assert_eq!(f.rigid_bodies().collect::<Vec<_>>(), bodies.clone());
        prop_assert_eq!(f.other_markers().collect::<Vec<_>>(), others);
        prop_assert_eq!(f.labeled_markers().collect::<Vec<_>>(), labeled);
        let got: Sets = f
            .marker_sets()
            .map(|s| (s.name.to_string(), s.markers.collect()))
            .collect();
        prop_assert_eq!(got, sets);
        let mut want = suffix;
        if !v.has_section_sizes() {
            want.precision_timestamp_secs = 0;
            want.precision_timestamp_frac = 0;
        }
        prop_assert_eq!(f.suffix, want);
        for b in &bodies {
            prop_assert!(f.rigid_body(b.id).is_some());
        }
    }

    #[test]
    fn natnet_mutated_frames_never_panic(
        (frame_number, _sets, others, bodies, labeled, suffix) in content(),
        v in version(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
        cut in any::<prop::sample::Index>(),
    ) {
        let content = FrameContent {
            frame_number,
            marker_sets: &[],
            other_markers: &others,
            rigid_bodies: &bodies,
            labeled_markers: &labeled,
            suffix,
        };
        let mut buf = vec![0u8; natnet::MAX_PACKET_SIZE];
        let n = natnet::write_frame_of_data(&mut buf, v, &content).unwrap();
        let mut d = buf[..n].to_vec();
        for (i, x) in flips {
            let i = i.index(d.len());
            d[i] ^= x;
        }
        let _ = FrameOfData::parse_datagram(&d, v);
        let c = cut.index(d.len());
        let _ = FrameOfData::parse_datagram(&d[..c], v);
        let _ = FrameOfData::parse_payload(&d[4..], v);
    }

    #[test]
    fn link_frames_round_trip_and_reject_any_corruption(
        seq in any::<u32>(),
        ts in any::<u64>(),
        m in message(),
        at in any::<prop::sample::Index>(),
        x in 1u8..=255,
    ) {
        let f = LinkFrame { seq, timestamp_us: ts, message: m };
        let mut buf = [0u8; MAX_FRAME];
        let n = f.encode(&mut buf).unwrap();
        prop_assert_eq!(LinkFrame::decode(&buf[..n]), Ok(f));
        let mut bad = buf[..n].to_vec();
        let i = at.index(n);
        bad[i] ^= x;
        prop_assert!(LinkFrame::decode(&bad).is_err());
        prop_assert!(LinkFrame::decode(&buf[..n - 1]).is_err());
    }

    #[test]
    fn link_decoder_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..100)) {
        let _ = LinkFrame::decode(&bytes);
    }

    #[test]
    fn filter_passes_only_strictly_newer_sequence_numbers(seqs in prop::collection::vec(0u32..40, 1..80)) {
        let mut filter = ReceiveFilter::new();
        let mut last: Option<u32> = None;
        for s in &seqs {
            let f = LinkFrame { seq: *s, timestamp_us: 0, message: Message::Heartbeat };
            let mut buf = [0u8; MAX_FRAME];
            let n = f.encode(&mut buf).unwrap();
            let ok = filter.accept(&buf[..n]).is_ok();
            let expect = last.is_none_or(|l| *s > l);
            prop_assert_eq!(ok, expect);
            if ok {
                last = Some(*s);
            }
        }
        let c = filter.counts();
        prop_assert_eq!(c.received, seqs.len() as u64);
        prop_assert_eq!(c.accepted + c.duplicate + c.out_of_order, c.received);
    }
}
