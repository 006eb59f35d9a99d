//! `NAT_MODELDEF` (5), the data descriptions a server sends in answer to
//! `NAT_REQUEST_MODELDEF` (4): which rigid bodies (and marker sets, skeletons, force plates,
//! devices, cameras, assets) it streams, by name and id. A client reads them to find the rigid
//! body a user names (`rigid_body = "Harpoon"`); the emulator writes them.
//!
//! Payload (after the NatNet SDK's client sources, versions 3.x and 4.x):
//!
//! ```text
//! i32 nDatasets
//! nDatasets * { i32 type; (4.1+) i32 size in bytes; description of that type }
//! type 0 marker set:  name; i32 n; n * name
//! type 1 rigid body:  name; i32 id; i32 parent id; f32[3] offset; (4.2+) f32[4] quaternion;
//!                     i32 nMarkers; nMarkers * f32[3]; nMarkers * i32 active label;
//!                     (4.0+) nMarkers * name
//! type 2 skeleton:    name; i32 id; i32 n; n * rigid body (as type 1)
//! type 3 force plate: i32 id; serial; f32 width, length; f32[3] origin; f32[12*12] calibration;
//!                     f32[4*3] corners; i32 plate type; i32 channel type; i32 n; n * name
//! type 4 device:      i32 id; name; serial; i32 device type; i32 channel type; i32 n; n * name
//! type 5 camera:      name; f32[3] position; f32[4] orientation
//! ```
//!
//! (names are NUL-terminated UTF-8). Only rigid bodies are kept; the other types are skipped,
//! by their byte size in 4.1+ (so types this parser does not know are skipped too), by their
//! layout before (an unknown type there cannot be skipped and is an error).

use super::{NatNetError, NatNetVersion, Reader, Writer, HEADER_SIZE, NAT_MODELDEF};

/// Dataset type of a marker set.
pub const DATASET_MARKER_SET: i32 = 0;
/// Dataset type of a rigid body.
pub const DATASET_RIGID_BODY: i32 = 1;
/// Dataset type of a skeleton.
pub const DATASET_SKELETON: i32 = 2;
/// Dataset type of a force plate.
pub const DATASET_FORCE_PLATE: i32 = 3;
/// Dataset type of a device.
pub const DATASET_DEVICE: i32 = 4;
/// Dataset type of a camera.
pub const DATASET_CAMERA: i32 = 5;

/// A rigid body as `NAT_MODELDEF` describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBodyDescription {
    /// The name given in Motive.
    pub name: String,
    /// The streaming id (the `id` of its rigid-body data in every frame).
    pub id: i32,
    /// The parent rigid body's id (-1: none).
    pub parent_id: i32,
    /// Offset from the parent (m).
    pub offset: [f32; 3],
    /// Marker positions in the body's frame (m).
    pub markers: Vec<[f32; 3]>,
}

/// 4.2 and later: a rigid body's description carries its orientation.
fn has_rigid_body_quaternion(v: NatNetVersion) -> bool {
    v.major > 4 || (v.major == 4 && v.minor >= 2)
}

fn read_rigid_body(
    r: &mut Reader<'_>,
    version: NatNetVersion,
) -> Result<RigidBodyDescription, NatNetError> {
    let name = r.cstr("rigid body name")?.to_string();
    let id = r.i32("rigid body id")?;
    let parent_id = r.i32("rigid body parent id")?;
    let offset = r.vec3("rigid body offset")?;
    if has_rigid_body_quaternion(version) {
        r.take(16, "rigid body orientation")?;
    }
    // Positions and labels: 16 bytes per marker at least (4.x adds a name each).
    let n = r.count("rigid body marker", 16)?;
    let mut markers = Vec::with_capacity(n);
    for _ in 0..n {
        markers.push(r.vec3("rigid body marker position")?);
    }
    r.take(4 * n, "rigid body marker labels")?;
    if version.major >= 4 {
        for _ in 0..n {
            r.cstr("rigid body marker name")?;
        }
    }
    Ok(RigidBodyDescription {
        name,
        id,
        parent_id,
        offset,
        markers,
    })
}

/// Skips `n` NUL-terminated names.
fn skip_names(r: &mut Reader<'_>, what: &'static str) -> Result<(), NatNetError> {
    let n = r.count(what, 1)?;
    for _ in 0..n {
        r.cstr(what)?;
    }
    Ok(())
}

/// Skips one dataset of a type other than a rigid body, by its layout (3.x, 4.0).
fn skip_dataset(r: &mut Reader<'_>, kind: i32, version: NatNetVersion) -> Result<(), NatNetError> {
    match kind {
        DATASET_MARKER_SET => {
            r.cstr("marker set name")?;
            skip_names(r, "marker set marker name")
        }
        DATASET_SKELETON => {
            r.cstr("skeleton name")?;
            r.i32("skeleton id")?;
            let n = r.count("skeleton bone", 1)?;
            for _ in 0..n {
                read_rigid_body(r, version)?;
            }
            Ok(())
        }
        DATASET_FORCE_PLATE => {
            r.i32("force plate id")?;
            r.cstr("force plate serial")?;
            r.take(4 * (2 + 3 + 144 + 12) + 8, "force plate geometry")?;
            skip_names(r, "force plate channel name")
        }
        DATASET_DEVICE => {
            r.i32("device id")?;
            r.cstr("device name")?;
            r.cstr("device serial")?;
            r.take(8, "device type")?;
            skip_names(r, "device channel name")
        }
        DATASET_CAMERA => {
            r.cstr("camera name")?;
            r.take(28, "camera pose").map(|_| ())
        }
        other => Err(NatNetError::UnknownDataset { kind: other }),
    }
}

/// Parses a `NAT_MODELDEF` payload of the given stream version into its rigid bodies (skeleton
/// bones are not included). Bounded like the frame parser: every count is checked against the
/// bytes left before it is used.
pub fn parse_model_def(
    payload: &[u8],
    version: NatNetVersion,
) -> Result<Vec<RigidBodyDescription>, NatNetError> {
    version.check_supported()?;
    let mut r = Reader::new(payload);
    let n = r.count("dataset", 4)?;
    let mut bodies = Vec::new();
    for _ in 0..n {
        let kind = r.i32("dataset type")?;
        if version.has_section_sizes() {
            let size = r.i32("dataset size")?;
            let size = usize::try_from(size).map_err(|_| NatNetError::NegativeCount {
                what: "dataset size",
                count: size,
            })?;
            let bytes = r.take(size, "dataset")?;
            if kind == DATASET_RIGID_BODY {
                let mut inner = Reader::new(bytes);
                bodies.push(read_rigid_body(&mut inner, version)?);
                if inner.remaining() != 0 {
                    return Err(NatNetError::SectionSize {
                        what: "rigid body description",
                        declared: size as i64,
                        actual: inner.pos,
                    });
                }
            }
        } else if kind == DATASET_RIGID_BODY {
            bodies.push(read_rigid_body(&mut r, version)?);
        } else {
            skip_dataset(&mut r, kind, version)?;
        }
    }
    if r.remaining() != 0 {
        return Err(NatNetError::TrailingBytes {
            count: r.remaining(),
        });
    }
    Ok(bodies)
}

fn write_cstr(w: &mut Writer<'_>, s: &str, what: &'static str) -> Result<(), NatNetError> {
    if s.as_bytes().contains(&0) {
        return Err(NatNetError::TooLarge {
            what,
            detail: "contains a NUL byte",
        });
    }
    w.bytes(s.as_bytes())?;
    w.u8(0)
}

/// Writes a `NAT_MODELDEF` datagram (header included) describing `bodies` as rigid-body
/// datasets of the given version (markers named `Marker1`, ... in 4.x); returns its length.
pub fn write_model_def(
    buf: &mut [u8],
    version: NatNetVersion,
    bodies: &[RigidBodyDescription],
) -> Result<usize, NatNetError> {
    version.check_supported()?;
    let mut w = Writer::new(buf);
    w.bytes(&[0; HEADER_SIZE])?;
    w.count(bodies.len(), "dataset")?;
    for b in bodies {
        w.i32(DATASET_RIGID_BODY)?;
        let size_at = if version.has_section_sizes() {
            let at = w.pos;
            w.i32(0)?;
            Some(at)
        } else {
            None
        };
        write_cstr(&mut w, &b.name, "rigid body name")?;
        w.i32(b.id)?;
        w.i32(b.parent_id)?;
        w.vec3(b.offset)?;
        if has_rigid_body_quaternion(version) {
            for c in [0.0, 0.0, 0.0, 1.0] {
                w.f32(c)?;
            }
        }
        w.count(b.markers.len(), "rigid body marker")?;
        for m in &b.markers {
            w.vec3(*m)?;
        }
        for (i, _) in b.markers.iter().enumerate() {
            w.i32(i as i32 + 1)?;
        }
        if version.major >= 4 {
            for (i, _) in b.markers.iter().enumerate() {
                write_cstr(&mut w, &format!("Marker{}", i + 1), "marker name")?;
            }
        }
        w.end_section(size_at);
    }
    w.finish(NAT_MODELDEF)
}

#[cfg(test)]
mod tests {
    use super::super::parse_header;
    use super::*;

    fn bodies() -> Vec<RigidBodyDescription> {
        vec![
            RigidBodyDescription {
                name: "Wand".into(),
                id: 7,
                parent_id: -1,
                offset: [0.0; 3],
                markers: vec![],
            },
            RigidBodyDescription {
                name: "Harpoon".into(),
                id: 1,
                parent_id: -1,
                offset: [0.0, 0.0, 0.0],
                markers: vec![[0.01, 0.0, 0.02], [-0.01, 0.0, 0.02], [0.0, 0.015, -0.01]],
            },
        ]
    }

    const VERSIONS: [NatNetVersion; 4] = [
        NatNetVersion::V3_1,
        NatNetVersion::V4_0,
        NatNetVersion::V4_1,
        NatNetVersion::new(4, 2, 0, 0),
    ];

    #[test]
    fn written_descriptions_read_back_in_every_version() {
        let mut buf = vec![0u8; super::super::MAX_PACKET_SIZE];
        for v in VERSIONS {
            let n = write_model_def(&mut buf, v, &bodies()).unwrap();
            let (id, payload) = parse_header(&buf[..n]).unwrap();
            assert_eq!(id, NAT_MODELDEF);
            assert_eq!(parse_model_def(payload, v).unwrap(), bodies(), "{v}");
        }
    }

    /// Hand-built 3.1 payload with a marker set, a camera and a device before the rigid body,
    /// as Motive sends them: skipped by their layout.
    #[test]
    fn other_datasets_are_skipped_without_sizes() {
        let mut p = Vec::new();
        let i32le = |p: &mut Vec<u8>, x: i32| p.extend_from_slice(&x.to_le_bytes());
        i32le(&mut p, 4);
        i32le(&mut p, DATASET_MARKER_SET);
        p.extend_from_slice(b"Harpoon\0");
        i32le(&mut p, 2);
        p.extend_from_slice(b"M1\0M2\0");
        i32le(&mut p, DATASET_CAMERA);
        p.extend_from_slice(b"Cam 1\0");
        p.extend_from_slice(&[0u8; 28]);
        i32le(&mut p, DATASET_DEVICE);
        i32le(&mut p, 3);
        p.extend_from_slice(b"NIDAQ\0SN1\0");
        p.extend_from_slice(&[0u8; 8]);
        i32le(&mut p, 1);
        p.extend_from_slice(b"ch0\0");
        i32le(&mut p, DATASET_RIGID_BODY);
        p.extend_from_slice(b"Harpoon\0");
        i32le(&mut p, 1);
        i32le(&mut p, -1);
        p.extend_from_slice(&[0u8; 12]);
        i32le(&mut p, 0);
        let got = parse_model_def(&p, NatNetVersion::V3_1).unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!((got[0].name.as_str(), got[0].id), ("Harpoon", 1));
        // An unknown type cannot be skipped without sizes.
        let mut q = Vec::new();
        i32le(&mut q, 1);
        i32le(&mut q, 42);
        assert_eq!(
            parse_model_def(&q, NatNetVersion::V3_1),
            Err(NatNetError::UnknownDataset { kind: 42 })
        );
        // With 4.1 sizes it is skipped.
        i32le(&mut q, 0);
        let mut r = Vec::new();
        i32le(&mut r, 1);
        i32le(&mut r, 42);
        i32le(&mut r, 3);
        r.extend_from_slice(&[9, 9, 9]);
        assert_eq!(parse_model_def(&r, NatNetVersion::V4_1), Ok(vec![]));
    }

    /// Every truncation and every single-byte corruption of a valid packet is an error or a
    /// result, never a panic or an out-of-bounds read.
    #[test]
    fn truncated_and_corrupt_payloads_are_errors() {
        let mut buf = vec![0u8; super::super::MAX_PACKET_SIZE];
        for v in VERSIONS {
            let n = write_model_def(&mut buf, v, &bodies()).unwrap();
            let payload = buf[HEADER_SIZE..n].to_vec();
            for cut in 0..payload.len() {
                assert!(
                    parse_model_def(&payload[..cut], v).is_err(),
                    "{v} cut {cut}"
                );
            }
            for i in 0..payload.len() {
                for x in [0x00, 0x7f, 0x80, 0xff] {
                    let mut p = payload.clone();
                    p[i] = x;
                    let _ = parse_model_def(&p, v);
                }
            }
        }
    }
}
