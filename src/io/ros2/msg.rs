//! The ROS 2 messages the bridge sends and takes, as serde structs whose
//! field order is the `.msg` definition's: CDR (the DDS wire format) encodes
//! a struct as its fields in order, so these are byte-compatible with the
//! generated C++ and Python types. Names and fields follow the ROS 2 message
//! packages (`builtin_interfaces`, `std_msgs`, `geometry_msgs`, `nav_msgs`,
//! `tf2_msgs`, `rosgraph_msgs`, `sensor_msgs`).

use serde::{Deserialize, Serialize};

use crate::model::geometry::Pose as PlanarPose;

/// `builtin_interfaces/Time`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// The time `t` seconds after zero (negative times clamp to zero; past
    /// 2038 the seconds saturate, as `builtin_interfaces` does).
    pub fn from_seconds(t: f64) -> Self {
        Self::from_nanos((t.max(0.0) * 1e9).round() as i64)
    }

    /// The time `ns` nanoseconds after zero.
    pub fn from_nanos(ns: i64) -> Self {
        let ns = ns.max(0);
        let sec = (ns / 1_000_000_000).min(i64::from(i32::MAX)) as i32;
        Self {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Seconds since zero.
    pub fn seconds(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// The rotation by `yaw` about z (REP 103: z up).
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

impl From<PlanarPose> for Pose {
    fn from(p: PlanarPose) -> Self {
        Self {
            position: Point {
                x: p.x,
                y: p.y,
                z: 0.0,
            },
            orientation: Quaternion::from_yaw(p.psi),
        }
    }
}

/// `geometry_msgs/Twist`: what `cmd_vel` carries.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// A `float64[36]` covariance: row-major 6×6 over x, y, z, roll, pitch, yaw.
/// CDR writes a fixed-size array as its elements with no length, which is
/// serde's tuple; serde derives arrays only up to 32 elements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Serialize for Covariance {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Elements;
        impl<'de> serde::de::Visitor<'de> for Elements {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 numbers")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Covariance, A::Error> {
                let mut c = [0.0; 36];
                for (i, v) in c.iter_mut().enumerate() {
                    *v = a
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(c))
            }
        }
        d.deserialize_tuple(36, Elements)
    }
}

/// `geometry_msgs/TwistStamped`: what `cmd_vel` carries from Jazzy's Nav2
/// (`enable_stamped_cmd_vel`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Covariance,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Covariance,
}

/// `nav_msgs/Odometry`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage`: what `tf` and `tf_static` carry.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}

/// `rosgraph_msgs/Clock`: what `/clock` carries.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

/// `sensor_msgs/JointState`: what `joint_states` carries (one entry per
/// joint; `effort` left empty when not measured, as ROS allows).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `std_msgs/String`: what `robot_description` carries.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

/// `std_msgs/Float64`: one signal a plotter (PlotJuggler, Foxglove,
/// `rqt_plot`) draws over time.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Float64 {
    pub data: f64,
}

/// `std_msgs/Bool`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Bool {
    pub data: bool,
}

/// `nav_msgs/Path`: the poses of a path, in the header's frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavPath {
    pub header: Header,
    pub poses: Vec<PoseStamped>,
}

/// A diagonal 6×6 covariance (x, y, z, roll, pitch, yaw).
pub fn diagonal_covariance(d: [f64; 6]) -> Covariance {
    let mut c = [0.0; 36];
    for (i, v) in d.into_iter().enumerate() {
        c[7 * i] = v;
    }
    Covariance(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The yaw by the bag reader's general ZYX decoder: an independent oracle.
    pub(super) fn yaw_of(q: &Quaternion) -> f64 {
        crate::model::geometry::quaternion_yaw(q.x, q.y, q.z, q.w)
    }

    #[test]
    fn time_splits_seconds_and_nanoseconds() {
        let t = Time::from_seconds(12.345_678_901);
        assert_eq!((t.sec, t.nanosec), (12, 345_678_901));
        assert_eq!(Time::from_seconds(-3.0), Time::default());
        assert_eq!(Time::from_nanos(i64::MAX).sec, i32::MAX);
        assert!((Time::from_nanos(1_500_000_000).seconds() - 1.5).abs() < 1e-15);
    }

    #[test]
    fn quaternion_is_a_unit_rotation_about_z() {
        for yaw in [-3.0, -0.4, 0.0, 1.0, 3.1] {
            let q = Quaternion::from_yaw(yaw);
            let n = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
            assert!((n - 1.0).abs() < 1e-15 && (yaw_of(&q) - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn covariance_diagonal_lands_on_the_diagonal() {
        let Covariance(c) = diagonal_covariance([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(c.iter().filter(|v| **v != 0.0).count(), 6);
        assert_eq!((c[0], c[7], c[35]), (1.0, 2.0, 6.0));
        // Written as 36 bare elements (a tuple), read back the same.
        let json = serde_json::to_string(&Covariance(c)).unwrap();
        assert_eq!(json.matches(',').count(), 35);
        let back: Covariance = serde_json::from_str(&json).unwrap();
        assert_eq!(back.0, c);
        assert!(serde_json::from_str::<Covariance>("[1.0, 2.0]").is_err());
    }
}
