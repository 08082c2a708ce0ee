//! The CDR (OMG XCDR1, little endian) encoder of the ROS 2 messages garcia-twin
//! writes into bags: the inverse of [`super::cdr`]'s decoder, with the same
//! layout (a 4-byte encapsulation header `00 01 00 00`, then the fields in
//! declaration order, each primitive aligned to its size counted from the end
//! of the header; strings a `uint32` length counting the NUL, then the bytes
//! and the NUL; sequences a `uint32` count, then the elements).

use crate::model::geometry::Pose;

/// One payload being written.
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// An empty little-endian payload (its encapsulation header only).
    pub fn new() -> Self {
        Self {
            buf: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend(v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend(v.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend(v.to_le_bytes());
    }

    /// A `string` (its length counts the terminating NUL).
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend(s.as_bytes());
        self.buf.push(0);
    }

    /// A `float64[]` sequence.
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
    }

    /// `builtin_interfaces/Time` of `ns` nanoseconds (negative times are 0).
    pub fn time(&mut self, ns: i64) {
        let ns = ns.max(0);
        let sec = (ns / 1_000_000_000).min(i64::from(i32::MAX)) as i32;
        self.i32(sec);
        self.u32((ns % 1_000_000_000) as u32);
    }

    /// `std_msgs/Header`.
    pub fn header(&mut self, stamp_ns: i64, frame_id: &str) {
        self.time(stamp_ns);
        self.string(frame_id);
    }

    /// Three doubles (`Vector3`, `Point`).
    pub fn vec3(&mut self, v: [f64; 3]) {
        for x in v {
            self.f64(x);
        }
    }

    /// `geometry_msgs/Pose` of a planar pose: z = 0, a rotation about z.
    pub fn pose(&mut self, p: Pose) {
        self.vec3([p.x, p.y, 0.0]);
        let (s, c) = (0.5 * p.psi).sin_cos();
        for q in [0.0, 0.0, s, c] {
            self.f64(q);
        }
    }

    /// The finished payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// `geometry_msgs/msg/Twist` with linear.x = `v`, angular.z = `omega`.
pub fn twist(v: f64, omega: f64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.vec3([v, 0.0, 0.0]);
    w.vec3([0.0, 0.0, omega]);
    w.finish()
}

/// `geometry_msgs/msg/PoseStamped`.
pub fn pose_stamped(stamp_ns: i64, frame: &str, p: Pose) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(stamp_ns, frame);
    w.pose(p);
    w.finish()
}

/// A diagonal 6×6 covariance (x, y, z, roll, pitch, yaw), row-major `float64[36]`.
fn covariance(w: &mut CdrWriter, d: [f64; 6]) {
    for i in 0..36 {
        w.f64(if i % 7 == 0 { d[i / 7] } else { 0.0 });
    }
}

/// What a `nav_msgs/msg/Odometry` carries besides its header: the pose in
/// the header's frame, the body twist (v, ω) in `child`, diagonal covariances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryFields<'a> {
    pub child: &'a str,
    pub pose: Pose,
    pub v: f64,
    pub omega: f64,
    pub pose_covariance: [f64; 6],
    pub twist_covariance: [f64; 6],
}

/// `nav_msgs/msg/Odometry`.
pub fn odometry(stamp_ns: i64, frame: &str, o: &OdometryFields<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(stamp_ns, frame);
    w.string(o.child);
    w.pose(o.pose);
    covariance(&mut w, o.pose_covariance);
    w.vec3([o.v, 0.0, 0.0]);
    w.vec3([0.0, 0.0, o.omega]);
    covariance(&mut w, o.twist_covariance);
    w.finish()
}

/// `tf2_msgs/msg/TFMessage` holding one transform, `parent` → `child`, of pose `p`.
pub fn tf(stamp_ns: i64, parent: &str, child: &str, p: Pose) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.u32(1);
    w.header(stamp_ns, parent);
    w.string(child);
    w.pose(p); // Transform: translation (Vector3) then rotation, the same layout as Pose.
    w.finish()
}

/// `sensor_msgs/msg/JointState` of named joints' positions and velocities (no efforts).
pub fn joint_state(stamp_ns: i64, names: &[&str], position: &[f64], velocity: &[f64]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(stamp_ns, "");
    w.u32(names.len() as u32);
    for n in names {
        w.string(n);
    }
    w.f64_seq(position);
    w.f64_seq(velocity);
    w.f64_seq(&[]);
    w.finish()
}

/// `geometry_msgs/msg/Vector3Stamped`.
pub fn vector3_stamped(stamp_ns: i64, frame: &str, v: [f64; 3]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(stamp_ns, frame);
    w.vec3(v);
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::run_log::cdr;

    #[test]
    fn twist_is_the_bytes_rosbags_writes() {
        // rosbags' serialize_cdr of Twist{linear (1, 0, 0), angular (0, 0, 6)}:
        // the same layout as cdr.rs's oracle, with the unused components zero.
        let b = twist(1.0, 6.0);
        assert_eq!(b.len(), 4 + 48);
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(&b[4..12], &1.0f64.to_le_bytes());
        assert_eq!(&b[44..52], &6.0f64.to_le_bytes());
        assert_eq!(cdr::twist(&b).unwrap(), [1.0, 6.0]);
    }

    #[test]
    fn poses_round_trip_through_the_bag_decoder() {
        // Frame ids of every length mod 4 exercise the alignment after the string.
        for frame in ["", "w", "wo", "odom", "world"] {
            for (ns, p) in [
                (0i64, Pose::new(0.0, 0.0, 0.0)),
                (12_000_000_345, Pose::new(1.5, -2.0, 2.5)),
                (3_999_999_999, Pose::new(-1e3, 7.25, -3.1)),
            ] {
                let m = cdr::pose_stamped(&pose_stamped(ns, frame, p)).unwrap();
                assert_eq!(m.stamp_ns, ns);
                assert_eq!((m.pose.x, m.pose.y, m.z), (p.x, p.y, 0.0));
                assert!((m.pose.psi - p.psi).abs() < 1e-14, "{frame}: {m:?}");
                assert!((m.quaternion_norm - 1.0).abs() < 1e-15);
                let o = OdometryFields {
                    child: "base_link",
                    pose: p,
                    v: 0.2,
                    omega: -0.5,
                    pose_covariance: [1.0; 6],
                    twist_covariance: [2.0; 6],
                };
                let bytes = odometry(ns, frame, &o);
                let m = cdr::odometry(&bytes).unwrap();
                assert_eq!((m.stamp_ns, m.pose.x, m.pose.y), (ns, p.x, p.y));
                // Nothing after the twist covariance: the decoder read it all.
                let cut = &bytes[..bytes.len() - 8];
                assert!(cdr::odometry(cut).is_err());
            }
        }
    }

    #[test]
    fn tf_and_joint_state_lay_out_their_sequences() {
        let b = tf(1_500_000_000, "odom", "base_link", Pose::new(1.0, 2.0, 0.0));
        // count 1; sec 1, nanosec 5e8; "odom\0" (len 5); pad to 4; "base_link\0" (len 10); pad to 8.
        assert_eq!(u32::from_le_bytes(b[4..8].try_into().unwrap()), 1);
        assert_eq!(i32::from_le_bytes(b[8..12].try_into().unwrap()), 1);
        assert_eq!(&b[20..25], b"odom\0");
        assert_eq!(u32::from_le_bytes(b[28..32].try_into().unwrap()), 10);
        assert_eq!(&b[32..42], b"base_link\0");
        // Translation x at payload offset 40 (the next multiple of 8 after 38).
        assert_eq!(&b[44..52], &1.0f64.to_le_bytes());
        assert_eq!(b.len(), 44 + 7 * 8);
        let j = joint_state(0, &["l", "r"], &[1.0, 2.0], &[3.0, 4.0]);
        // Header (8 + 4 + 1 -> 13), pad 16: count 2; "l\0" (length 20..24) 24..26; pad 28,
        // "r\0" 32..34; pad 36: count 2, pad 40: 1.0, 2.0; count 2 (56..60), pad 64: 3.0,
        // 4.0; count 0 (80..84).
        let body = &j[4..];
        assert_eq!(u32::from_le_bytes(body[16..20].try_into().unwrap()), 2);
        assert_eq!(&body[40..48], &1.0f64.to_le_bytes());
        assert_eq!(&body[64..72], &3.0f64.to_le_bytes());
        assert_eq!(body.len(), 84);
    }
}
