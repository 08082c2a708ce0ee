//! The ROS 2 bridge: the twin's topics on a DDS network, through
//! `ros2-client` (pure Rust on RustDDS; no ROS install). [`msg`] holds the
//! message types, [`qos`] the QoS each topic takes (the ROS defaults), and
//! [`node`] (with the `ros2` cargo feature, on by default) the node with its
//! publishers and its `cmd_vel` subscription, [`robot`] the robot's body
//! (URDF, joints, fixed transforms, pose sensor) and [`topics`] every topic
//! and frame once, from which docs/ros2.md's tables are generated.

#[cfg(feature = "ros2")]
pub mod control_node;
pub mod msg;
#[cfg(feature = "ros2")]
pub mod node;
pub mod qos;
pub mod robot;
#[cfg(feature = "ros2")]
pub mod shadow_node;
pub mod topics;

use crate::model::geometry::Pose as PlanarPose;
use crate::sim::live::LiveState;
use msg::{
    Header, Odometry, Pose, PoseStamped, PoseWithCovariance, TFMessage, Time, Transform,
    TransformStamped, Twist, TwistWithCovariance, Vector3, diagonal_covariance,
};

/// The odometry frame (REP 105).
pub const ODOM_FRAME: &str = "odom";
/// The robot's body frame (REP 105).
pub const BASE_FRAME: &str = "base_link";
/// The world frame of the ground truth: the scenario's own frame.
pub const WORLD_FRAME: &str = "world";

/// Pose covariance of the encoder odometry: x, y and yaw small (1e-3, as
/// `diff_drive_controller`'s example configurations), z, roll and pitch not
/// measured by a planar robot (1e6, "ignore" to robot_localization).
pub const ODOM_POSE_COVARIANCE: [f64; 6] = [1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3];
/// Twist covariance of the encoder odometry (same reading as the pose's).
pub const ODOM_TWIST_COVARIANCE: [f64; 6] = [1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3];

/// Frame names with an optional prefix (`robot1/odom`), for several robots
/// on one network.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Frames {
    /// Prepended to every frame name, with a `/` ("" for none).
    pub prefix: String,
}

impl Frames {
    /// The frame `name` with the prefix.
    pub fn name(&self, name: &str) -> String {
        if self.prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}/{name}", self.prefix)
        }
    }
}

/// The `nav_msgs/Odometry` of a state: the encoder pose in `odom`, the
/// encoder twist in `base_link`.
pub fn odometry(s: &LiveState, stamp: Time, frames: &Frames) -> Odometry {
    Odometry {
        header: header(stamp, frames.name(ODOM_FRAME)),
        child_frame_id: frames.name(BASE_FRAME),
        pose: PoseWithCovariance {
            pose: Pose::from(s.odom),
            covariance: diagonal_covariance(ODOM_POSE_COVARIANCE),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: s.v,
                    ..Vector3::default()
                },
                angular: Vector3 {
                    z: s.omega,
                    ..Vector3::default()
                },
            },
            covariance: diagonal_covariance(ODOM_TWIST_COVARIANCE),
        },
    }
}

/// The `tf` message of a state: odom → base_link, the odometry's pose.
pub fn odom_transform(s: &LiveState, stamp: Time, frames: &Frames) -> TFMessage {
    TFMessage {
        transforms: vec![transform(
            header(stamp, frames.name(ODOM_FRAME)),
            frames.name(BASE_FRAME),
            s.odom,
        )],
    }
}

/// The true pose of a state in the world frame (one frame for all robots:
/// never prefixed).
pub fn ground_truth(s: &LiveState, stamp: Time) -> PoseStamped {
    PoseStamped {
        header: header(stamp, WORLD_FRAME.to_string()),
        pose: Pose::from(s.truth),
    }
}

fn header(stamp: Time, frame_id: String) -> Header {
    Header { stamp, frame_id }
}

fn transform(header: Header, child: String, p: PlanarPose) -> TransformStamped {
    let pose = Pose::from(p);
    TransformStamped {
        header,
        child_frame_id: child,
        transform: Transform {
            translation: Vector3 {
                x: pose.position.x,
                y: pose.position.y,
                z: pose.position.z,
            },
            rotation: pose.orientation,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> LiveState {
        LiveState {
            t: 1.0,
            truth: PlanarPose::new(3.0, 4.0, 1.0),
            odom: PlanarPose::new(0.5, -0.25, -2.0),
            v: 0.2,
            omega: 0.5,
            wheel_angle: [1.0, 2.0],
            wheel_speed: [3.0, 4.0],
            commanded: true,
        }
    }

    #[test]
    fn odometry_and_tf_carry_the_same_pose_in_rep105_frames() {
        let s = state();
        let stamp = Time::from_seconds(7.25);
        let f = Frames {
            prefix: "robot1".into(),
        };
        let o = odometry(&s, stamp, &f);
        let tf = odom_transform(&s, stamp, &f);
        assert_eq!(o.header.frame_id, "robot1/odom");
        assert_eq!(o.child_frame_id, "robot1/base_link");
        let t = &tf.transforms[0];
        assert_eq!(
            (t.header.stamp, &*t.child_frame_id),
            (stamp, "robot1/base_link")
        );
        assert_eq!(t.transform.translation.x, o.pose.pose.position.x);
        let q = &o.pose.pose.orientation;
        assert!((crate::model::geometry::quaternion_yaw(q.x, q.y, q.z, q.w) + 2.0).abs() < 1e-12);
        assert_eq!(
            (o.twist.twist.linear.x, o.twist.twist.angular.z),
            (0.2, 0.5)
        );
        let g = ground_truth(&s, stamp);
        assert_eq!(
            (g.header.frame_id.as_str(), g.pose.position.y),
            ("world", 4.0)
        );
    }
}
