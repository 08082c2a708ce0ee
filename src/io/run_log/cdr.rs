//! A small decoder of the CDR (OMG XCDR1) payloads ROS 2 writes into bags,
//! for the four message types a calibration log needs.
//!
//! Layout of a payload: a 4-byte encapsulation header (`00 01`: little endian,
//! `00 00`: big endian; two option bytes), then the fields in declaration
//! order. Each primitive is aligned to its own size (at most 8) counted from
//! the end of the header; strings are a `uint32` length that includes the
//! terminating NUL, then the bytes; sequences are a `uint32` count, then the
//! elements; fixed arrays are the elements alone.

use crate::model::geometry::{Pose, quaternion_yaw};

/// The ROS 2 types the log reader decodes.
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";
pub const TWIST: &str = "geometry_msgs/msg/Twist";
pub const FLOAT64_MULTI_ARRAY: &str = "std_msgs/msg/Float64MultiArray";

/// A cursor over one payload.
struct Cdr<'a> {
    buf: &'a [u8],
    /// Offset from the start of the payload (after the encapsulation header).
    pos: usize,
    little: bool,
}

impl<'a> Cdr<'a> {
    fn new(data: &'a [u8]) -> Result<Self, String> {
        if data.len() < 4 {
            return Err(format!(
                "{} bytes: too short for the CDR encapsulation header",
                data.len()
            ));
        }
        let little = match (data[0], data[1]) {
            (0, 1) => true,
            (0, 0) => false,
            (a, b) => {
                return Err(format!(
                    "encapsulation {a:#04x} {b:#04x} is not plain CDR (00 00 or 00 01)"
                ));
            }
        };
        Ok(Self {
            buf: &data[4..],
            pos: 0,
            little,
        })
    }

    fn align(&mut self, n: usize) {
        self.pos = self.pos.div_ceil(n) * n;
    }

    /// The next `N` bytes of `field` (its name in errors).
    fn take<const N: usize>(&mut self, field: &str) -> Result<[u8; N], String> {
        self.align(N);
        let end = self.pos + N;
        let bytes = self.buf.get(self.pos..end).ok_or_else(|| {
            format!(
                "the payload ends at byte {}, before {field} (bytes {} to {})",
                self.buf.len() + 4,
                self.pos + 4,
                end + 4
            )
        })?;
        self.pos = end;
        Ok(bytes.try_into().expect("slice of length N"))
    }

    fn u32(&mut self, field: &str) -> Result<u32, String> {
        let b = self.take::<4>(field)?;
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn i32(&mut self, field: &str) -> Result<i32, String> {
        Ok(self.u32(field)? as i32)
    }

    fn f64(&mut self, field: &str) -> Result<f64, String> {
        let b = self.take::<8>(field)?;
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    fn skip_bytes(&mut self, n: usize, field: &str) -> Result<(), String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| {
                format!("{field}: a length of {n} bytes runs past the end of the payload")
            })?;
        self.pos = end;
        Ok(())
    }

    fn string(&mut self, field: &str) -> Result<(), String> {
        let n = self.u32(field)? as usize;
        self.skip_bytes(n, field)
    }

    /// `builtin_interfaces/Time` in nanoseconds.
    fn time_ns(&mut self) -> Result<i64, String> {
        let sec = i64::from(self.i32("header.stamp.sec")?);
        let nanosec = i64::from(self.u32("header.stamp.nanosec")?);
        if nanosec >= 1_000_000_000 {
            return Err(format!(
                "header.stamp.nanosec = {nanosec} is not below 1000000000 (one second)"
            ));
        }
        Ok(sec * 1_000_000_000 + nanosec)
    }

    /// `std_msgs/Header`: the stamp [ns]; the frame id is skipped.
    fn header(&mut self) -> Result<i64, String> {
        let t = self.time_ns()?;
        self.string("header.frame_id")?;
        Ok(t)
    }

    /// Three doubles, `{prefix}.x`, `.y`, `.z`.
    fn vec3(&mut self, prefix: &str) -> Result<[f64; 3], String> {
        let mut v = [0.0; 3];
        for (k, name) in v.iter_mut().zip(["x", "y", "z"]) {
            *k = self.f64(&format!("{prefix}.{name}"))?;
        }
        Ok(v)
    }

    /// `geometry_msgs/Pose`: its position and its orientation, normalised.
    fn pose(&mut self) -> Result<(Pose, f64, f64), String> {
        let [x, y, z] = self.vec3("pose.position")?;
        let [qx, qy, qz] = self.vec3("pose.orientation")?;
        let qw = self.f64("pose.orientation.w")?;
        let (q, norm) = normalised([qx, qy, qz, qw])?;
        Ok((
            Pose::new(x, y, quaternion_yaw(q[0], q[1], q[2], q[3])),
            z,
            norm,
        ))
    }

    fn skip_f64s(&mut self, n: usize, field: &str) -> Result<(), String> {
        // Bounded by the payload: each read past its end is an error.
        for _ in 0..n {
            self.f64(field)?;
        }
        Ok(())
    }
}

/// A quaternion `[x, y, z, w]` divided by its norm, and the norm. Zero and
/// non-finite quaternions are refused (they are no rotation). The norm is
/// taken on the quaternion scaled by its largest component, so that neither
/// 1e-200 nor 1e200 components under- or overflow.
pub fn normalised(q: [f64; 4]) -> Result<([f64; 4], f64), String> {
    let shown = || {
        q.map(crate::io::run_log::show)
            .iter()
            .zip(["x", "y", "z", "w"])
            .map(|(v, k)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if !q.iter().all(|v| v.is_finite()) {
        return Err(format!(
            "pose.orientation ({}) is not a finite quaternion",
            shown()
        ));
    }
    let m = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m == 0.0 {
        return Err("pose.orientation is the zero quaternion: no rotation".into());
    }
    let s = q.map(|v| v / m);
    let n = s.iter().map(|v| v * v).sum::<f64>().sqrt();
    Ok((s.map(|v| v / n), n * m))
}

/// A decoded pose message: its header stamp \[ns\] and the planar pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    pub stamp_ns: i64,
    pub pose: Pose,
    /// `pose.position.z` \[m\] (not used, but checked).
    pub z: f64,
    /// The norm of the orientation quaternion as logged (the pose's yaw is
    /// that of the normalised quaternion).
    pub quaternion_norm: f64,
}

/// `geometry_msgs/msg/PoseStamped`.
pub fn pose_stamped(data: &[u8]) -> Result<StampedPose, String> {
    let mut c = Cdr::new(data)?;
    let stamp_ns = c.header()?;
    let (pose, z, quaternion_norm) = c.pose()?;
    Ok(StampedPose {
        stamp_ns,
        pose,
        z,
        quaternion_norm,
    })
}

/// `nav_msgs/msg/Odometry`: the header stamp and the pose (twist and covariances skipped).
pub fn odometry(data: &[u8]) -> Result<StampedPose, String> {
    let mut c = Cdr::new(data)?;
    let stamp_ns = c.header()?;
    c.string("child_frame_id")?;
    let (pose, z, quaternion_norm) = c.pose()?;
    c.skip_f64s(36, "pose.covariance")?;
    c.vec3("twist.twist.linear")?;
    c.vec3("twist.twist.angular")?;
    c.skip_f64s(36, "twist.covariance")?;
    Ok(StampedPose {
        stamp_ns,
        pose,
        z,
        quaternion_norm,
    })
}

/// `geometry_msgs/msg/Twist`: (linear.x, angular.z) = (v, ω).
pub fn twist(data: &[u8]) -> Result<[f64; 2], String> {
    let mut c = Cdr::new(data)?;
    let lin = c.vec3("linear")?;
    let ang = c.vec3("angular")?;
    // The unused four are checked too: a NaN there is a corrupt message.
    for (v, k) in lin.iter().chain(&ang).zip([
        "linear.x",
        "linear.y",
        "linear.z",
        "angular.x",
        "angular.y",
        "angular.z",
    ]) {
        if !v.is_finite() {
            return Err(format!("{k} is not a finite number ({v})"));
        }
    }
    Ok([lin[0], ang[2]])
}

/// `std_msgs/msg/Float64MultiArray` holding exactly `[left, right]` wheel speeds.
pub fn wheel_array(data: &[u8]) -> Result<[f64; 2], String> {
    let mut c = Cdr::new(data)?;
    let dims = c.u32("layout.dim")?;
    // A wrong count of dimensions shows as a payload too short further on: say it.
    let said = |e: String| {
        if dims == 0 {
            e
        } else {
            format!("{e} (after the {dims} dimensions that layout.dim gives)")
        }
    };
    // Bounded by the payload: each read past its end is an error.
    for _ in 0..dims {
        c.string("layout.dim.label").map_err(said)?;
        c.u32("layout.dim.size").map_err(said)?;
        c.u32("layout.dim.stride").map_err(said)?;
    }
    let offset = c.u32("layout.data_offset").map_err(said)? as usize;
    let n = c.u32("data").map_err(said)? as usize;
    if n.saturating_sub(offset) != 2 {
        return Err(format!(
            "data holds {n} values and layout.data_offset skips {offset}: the values after \
             the offset must be exactly two, [left, right] wheel speeds [rad/s]"
        ));
    }
    c.skip_f64s(offset, "data")?;
    Ok([c.f64("data[left]")?, c.f64("data[right]")?])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An independent little-endian CDR writer for the tests: explicit byte
    /// offsets, each field aligned by hand.
    #[derive(Default)]
    struct W(Vec<u8>);
    impl W {
        fn pad(&mut self, n: usize) {
            // Alignment counts from the end of the 4-byte header.
            while !(self.0.len() - 4).is_multiple_of(n) {
                self.0.push(0);
            }
        }
        fn u32(&mut self, v: u32) {
            self.pad(4);
            self.0.extend(v.to_le_bytes());
        }
        fn f64(&mut self, v: f64) {
            self.pad(8);
            self.0.extend(v.to_le_bytes());
        }
        fn string(&mut self, s: &str) {
            self.u32(s.len() as u32 + 1);
            self.0.extend(s.as_bytes());
            self.0.push(0);
        }
        fn new() -> Self {
            W(vec![0, 1, 0, 0])
        }
    }

    #[test]
    fn twist_matches_the_bytes_rosbags_writes() {
        // rosbags' serialize_cdr of Twist{linear (1, 2, 3), angular (4, 5, 6)}.
        let hex = "00010000000000000000f03f00000000000000400000000000000840\
                   000000000000104000000000000014400000000000001840";
        let bytes: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect();
        assert_eq!(twist(&bytes).unwrap(), [1.0, 6.0]);
        // Cut short: an error, not a panic.
        let e = twist(&bytes[..30]).unwrap_err();
        assert!(
            e.contains("payload ends") && e.contains("before angular.x"),
            "{e}"
        );
    }

    #[test]
    fn pose_stamped_aligns_after_an_odd_frame_id() {
        for frame in ["", "w", "world", "mocap_frame"] {
            let mut w = W::new();
            w.u32(12); // sec
            w.u32(345); // nanosec
            w.string(frame);
            for v in [1.5, -2.0, 0.1] {
                w.f64(v);
            }
            let psi: f64 = 2.5;
            for v in [0.0, 0.0, (psi / 2.0).sin(), (psi / 2.0).cos()] {
                w.f64(v);
            }
            let p = pose_stamped(&w.0).unwrap();
            assert_eq!(p.stamp_ns, 12_000_000_345);
            assert_eq!((p.pose.x, p.pose.y), (1.5, -2.0));
            assert!((p.pose.psi - psi).abs() < 1e-15, "{frame}: {}", p.pose.psi);
        }
    }

    #[test]
    fn odometry_and_multi_array() {
        let mut w = W::new();
        w.u32(1);
        w.u32(2);
        w.string("odom");
        w.string("base_link");
        for v in [3.0, 4.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
            w.f64(v);
        }
        for _ in 0..36 + 6 + 36 {
            w.f64(9.0);
        }
        let p = odometry(&w.0).unwrap();
        assert_eq!(
            (p.stamp_ns, p.pose.x, p.pose.y, p.pose.psi),
            (1_000_000_002, 3.0, 4.0, 0.0)
        );
        assert!(odometry(&w.0[..w.0.len() - 8]).is_err());

        let mut w = W::new();
        w.u32(1);
        w.string("wheels");
        w.u32(2);
        w.u32(2);
        w.u32(1); // data_offset
        w.u32(3);
        for v in [0.0, -1.25, 7.5] {
            w.f64(v);
        }
        assert_eq!(wheel_array(&w.0).unwrap(), [-1.25, 7.5]);
        let mut w = W::new();
        w.u32(0);
        w.u32(0);
        w.u32(3);
        for v in [1.0, 2.0, 3.0] {
            w.f64(v);
        }
        assert!(wheel_array(&w.0).unwrap_err().contains("exactly two"));
    }

    #[test]
    fn yaw_of_rotations_about_z_and_tilted() {
        for psi in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let (s, c) = (psi / 2.0f64).sin_cos();
            assert!((quaternion_yaw(0.0, 0.0, s, c) - psi).abs() < 1e-15);
        }
        // Tilted (roll 0.1 after yaw 0.7): the ZYX yaw is still 0.7.
        let (sy, cy) = (0.35f64).sin_cos();
        let (sr, cr) = (0.05f64).sin_cos();
        let (w, x, y, z) = (cy * cr, cy * sr, sy * sr, sy * cr);
        assert!((quaternion_yaw(x, y, z, w) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn bad_headers_are_errors() {
        assert!(twist(&[0, 1]).is_err());
        assert!(twist(&[0, 7, 0, 0]).unwrap_err().contains("not plain CDR"));
    }
}
