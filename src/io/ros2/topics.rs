//! The topics and frames of `ros2 sim`, each once: the node creates its
//! endpoints from these entries (name, type, QoS) and docs/ros2.md's tables
//! are generated from them ([`topic_table`], [`frame_table`]; tests/docs.rs
//! keeps them current).

use super::qos::{self, TopicQos};
use super::robot::{CASTER_LINK, LEFT_WHEEL_LINK, RIGHT_WHEEL_LINK};
use super::{BASE_FRAME, ODOM_FRAME, WORLD_FRAME};

/// One topic of the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topic {
    /// Name, relative to the namespace unless it starts with `/`.
    pub name: &'static str,
    /// Message package (`nav_msgs`).
    pub package: &'static str,
    /// Message type in its package (`Odometry`).
    pub type_name: &'static str,
    /// The node publishes it (false: subscribes).
    pub published: bool,
    /// Its QoS.
    pub qos: TopicQos,
    /// What it carries, for the table.
    pub content: &'static str,
}

/// `cmd_vel` as a Twist (the TwistStamped variant differs in type only).
pub const CMD_VEL: Topic = Topic {
    name: "cmd_vel",
    package: "geometry_msgs",
    type_name: "Twist",
    published: false,
    qos: qos::DEFAULT,
    content: "`linear.x` [m/s] and `angular.z` [rad/s], held until the next (0.5 s `cmd_vel_timeout`); \
              `geometry_msgs/TwistStamped` instead when its publisher has that type or with `--stamped`",
};
/// `odom`.
pub const ODOM: Topic = Topic {
    name: "odom",
    package: "nav_msgs",
    type_name: "Odometry",
    published: true,
    qos: qos::DEFAULT,
    content: "`odom` → `base_link`: wheel-encoder dead reckoning from the start pose, twist r (ω_l + ω_r)/2, \
              r (ω_r − ω_l)/B; covariance 1e-3 on x, y, yaw, 1e6 on z, roll, pitch",
};
/// `tf`.
pub const TF: Topic = Topic {
    name: "tf",
    package: "tf2_msgs",
    type_name: "TFMessage",
    published: true,
    qos: qos::TF,
    content: "`odom` → `base_link` (the odometry's pose and stamp) and `base_link` → each wheel at its angle",
};
/// `tf_static`.
pub const TF_STATIC: Topic = Topic {
    name: "tf_static",
    package: "tf2_msgs",
    type_name: "TFMessage",
    published: true,
    qos: qos::TF_STATIC,
    content: "the URDF's fixed joints: `base_link` → `caster_wheel`, once, latched",
};
/// `joint_states`.
pub const JOINT_STATES: Topic = Topic {
    name: "joint_states",
    package: "sensor_msgs",
    type_name: "JointState",
    published: true,
    qos: qos::DEFAULT,
    content: "`left_wheel_joint`, `right_wheel_joint`: angle [rad] and speed [rad/s], no effort",
};
/// `ground_truth/pose`.
pub const GROUND_TRUTH: Topic = Topic {
    name: "ground_truth/pose",
    package: "geometry_msgs",
    type_name: "PoseStamped",
    published: true,
    qos: qos::DEFAULT,
    content: "the true pose in `world` (the scenario's frame, never prefixed)",
};
/// `mocap/pose`.
pub const MOCAP: Topic = Topic {
    name: "mocap/pose",
    package: "geometry_msgs",
    type_name: "PoseStamped",
    published: true,
    qos: qos::DEFAULT,
    content: "the scenario's `[sensor]` in `world`: its rate, latency and noise, stamped with the instant \
              the pose was taken (arriving `latency` later)",
};
/// `robot_description`.
pub const ROBOT_DESCRIPTION: Topic = Topic {
    name: "robot_description",
    package: "std_msgs",
    type_name: "String",
    published: true,
    qos: qos::DESCRIPTION,
    content: "the URDF made from the asset: `base_link`, two wheels on continuous joints, the caster; once, latched",
};
/// `/clock`.
pub const CLOCK: Topic = Topic {
    name: "/clock",
    package: "rosgraph_msgs",
    type_name: "Clock",
    published: true,
    qos: qos::CLOCK,
    content: "with `--sim-time` only, from the first robot: the simulated time after each period",
};

/// Every topic, in the table's order.
pub const ALL: [Topic; 9] = [
    CMD_VEL,
    ODOM,
    TF,
    TF_STATIC,
    JOINT_STATES,
    GROUND_TRUTH,
    MOCAP,
    ROBOT_DESCRIPTION,
    CLOCK,
];

/// First line of the generated topic table in docs/ros2.md.
pub const TOPIC_TABLE_BEGIN: &str =
    "<!-- ros2-topic-table:begin (generated: garcia_twin::io::ros2::topics::topic_table) -->";
/// Last line of the generated topic table.
pub const TOPIC_TABLE_END: &str = "<!-- ros2-topic-table:end -->";
/// First line of the generated frame table in docs/ros2.md.
pub const FRAME_TABLE_BEGIN: &str =
    "<!-- ros2-frame-table:begin (generated: garcia_twin::io::ros2::topics::frame_table) -->";
/// Last line of the generated frame table.
pub const FRAME_TABLE_END: &str = "<!-- ros2-frame-table:end -->";

fn qos_words(q: TopicQos) -> String {
    format!(
        "{}, {}, keep last {}",
        if q.reliable {
            "reliable"
        } else {
            "best effort"
        },
        if q.transient_local {
            "transient local"
        } else {
            "volatile"
        },
        q.depth
    )
}

/// The Markdown table of [`ALL`].
pub fn topic_table() -> String {
    let mut s =
        String::from("| topic | type | direction | QoS | content |\n|---|---|---|---|---|\n");
    for t in ALL {
        s.push_str(&format!(
            "| `{}` | `{}/{}` | {} | {} | {} |\n",
            t.name,
            t.package,
            t.type_name,
            if t.published { "out" } else { "in" },
            qos_words(t.qos),
            t.content
        ));
    }
    s
}

/// The frames: (frame, parent, carried by, what it is).
pub const FRAMES: [(&str, &str, &str, &str); 6] = [
    (
        WORLD_FRAME,
        "",
        "`ground_truth/pose`, `mocap/pose`",
        "the scenario's frame; one for all robots, never prefixed",
    ),
    (
        ODOM_FRAME,
        "",
        "`odom`, `tf`",
        "REP 105's odometry frame: the start pose, where `base_link` begins",
    ),
    (
        BASE_FRAME,
        ODOM_FRAME,
        "`tf`",
        "the axle midpoint P on the floor, x forward, y left, z up (REP 103)",
    ),
    (
        LEFT_WHEEL_LINK,
        BASE_FRAME,
        "`tf`",
        "the left wheel's hub, (0, B/2, r), turning about y",
    ),
    (
        RIGHT_WHEEL_LINK,
        BASE_FRAME,
        "`tf`",
        "the right wheel's hub, (0, −B/2, r), turning about y",
    ),
    (
        CASTER_LINK,
        BASE_FRAME,
        "`tf_static`",
        "the caster, (`wheels.caster_x`, 0, its drawn radius)",
    ),
];

/// The Markdown table of [`FRAMES`].
pub fn frame_table() -> String {
    let mut s = String::from("| frame | parent | on | what |\n|---|---|---|---|\n");
    for (f, parent, on, what) in FRAMES {
        let parent = if parent.is_empty() {
            "—".to_string()
        } else {
            format!("`{parent}`")
        };
        s.push_str(&format!("| `{f}` | {parent} | {on} | {what} |\n"));
    }
    s
}
