//! The QoS of each topic: the profile a ROS 2 node of the same role uses, so
//! that every standard peer (rviz, Nav2, `ros2 topic echo`, `ros2 bag`) matches.
//!
//! - `cmd_vel`, `odom`, `ground_truth/pose`: rclcpp's default
//!   (`rmw_qos_profile_default`: reliable, volatile, keep last 10), what
//!   `diff_drive_controller` subscribes and publishes with.
//! - `tf`: tf2_ros's `DynamicBroadcasterQoS` (reliable, volatile, keep last 100).
//! - `joint_states`, `mocap/pose`: rclcpp's default too (what
//!   `joint_state_broadcaster` and the motion-capture drivers publish with;
//!   a reliable writer also matches the best-effort readers of
//!   `SensorDataQoS`).
//! - `tf_static`: tf2_ros's `StaticBroadcasterQoS` (reliable, transient local, keep last 1).
//! - `robot_description`: `robot_state_publisher`'s (reliable, transient
//!   local, keep last 1), so that rviz started later still gets the URDF.
//! - `/clock`: rclcpp's `ClockQoS`, which the time source of every node with
//!   `use_sim_time` subscribes with and Gazebo's bridge and `ros2 bag play`
//!   publish with: `rmw_qos_profile_sensor_data` with depth 1 (best effort,
//!   volatile, keep last 1; rclcpp/src/rclcpp/qos.cpp).

/// A topic's QoS: the three policies ROS 2 profiles set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicQos {
    /// Reliable (true) or best effort.
    pub reliable: bool,
    /// Transient local (late joiners get the last samples) or volatile.
    pub transient_local: bool,
    /// Keep-last depth.
    pub depth: usize,
}

/// rclcpp's default profile (`rmw_qos_profile_default`).
pub const DEFAULT: TopicQos = TopicQos {
    reliable: true,
    transient_local: false,
    depth: 10,
};

/// tf2_ros's `DynamicBroadcasterQoS`.
pub const TF: TopicQos = TopicQos {
    reliable: true,
    transient_local: false,
    depth: 100,
};

/// tf2_ros's `StaticBroadcasterQoS`.
pub const TF_STATIC: TopicQos = TopicQos {
    reliable: true,
    transient_local: true,
    depth: 1,
};

/// rclcpp's `ClockQoS`.
pub const CLOCK: TopicQos = TopicQos {
    reliable: false,
    transient_local: false,
    depth: 1,
};

/// `robot_state_publisher`'s `robot_description` profile: `QoS(1).transient_local()`.
pub const DESCRIPTION: TopicQos = TopicQos {
    reliable: true,
    transient_local: true,
    depth: 1,
};
