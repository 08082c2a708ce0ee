//! The robot's body on the network: its URDF (`robot_description`), its
//! wheel joints (`joint_states` and the wheels' transforms, what
//! `robot_state_publisher` would broadcast from them), the fixed transforms
//! of `tf_static`, and the pose sensor's `mocap/pose`. Joint names follow
//! `diff_drive_controller`'s configurations (`left_wheel_joint`,
//! `right_wheel_joint`); link names are frames, prefixed like `odom` and
//! `base_link`.

use std::fmt::Write as _;

use super::msg::{
    Header, JointState, Pose, PoseStamped, Quaternion, TFMessage, Time, Transform,
    TransformStamped, Vector3,
};
use super::{BASE_FRAME, Frames, WORLD_FRAME};
use crate::model::geometry::Pose as PlanarPose;
use crate::model::robot::Robot;
use crate::sim::live::LiveState;

/// The left wheel's joint (`diff_drive_controller`'s `left_wheel_names`).
pub const LEFT_WHEEL_JOINT: &str = "left_wheel_joint";
/// The right wheel's joint (`right_wheel_names`).
pub const RIGHT_WHEEL_JOINT: &str = "right_wheel_joint";
/// The left wheel's link (frame).
pub const LEFT_WHEEL_LINK: &str = "left_wheel";
/// The right wheel's link (frame).
pub const RIGHT_WHEEL_LINK: &str = "right_wheel";
/// The caster's link (frame), fixed to `base_link`.
pub const CASTER_LINK: &str = "caster_wheel";
/// The caster's fixed joint.
pub const CASTER_JOINT: &str = "caster_joint";
/// Radius the caster is drawn with \[m\]: the asset gives its position, not
/// its size; it only shapes the picture.
pub const CASTER_DRAWN_RADIUS: f64 = 0.02;
/// Width the wheels are drawn with \[m\] (picture only).
pub const WHEEL_DRAWN_WIDTH: f64 = 0.02;

/// Where a wheel's joint sits in `base_link`: on the axle, ±B/2 to the side,
/// at its radius above the floor (`base_link` is the axle midpoint P on
/// the floor, REP 105's planar convention).
fn wheel_origin(robot: &Robot, side: usize) -> Vector3 {
    let b = robot.geometry.wheel_separation;
    Vector3 {
        x: 0.0,
        y: if side == 0 { 0.5 * b } else { -0.5 * b },
        z: robot.wheel_radii()[side],
    }
}

/// The caster's fixed place in `base_link`.
fn caster_origin(robot: &Robot) -> Vector3 {
    Vector3 {
        x: robot.wheels.caster_x,
        y: 0.0,
        z: CASTER_DRAWN_RADIUS,
    }
}

/// The URDF of `robot` (`robot_description`): `base_link` with the chassis
/// box, two continuous wheel joints about y (positive spin rolls forward,
/// REP 103) and the caster on a fixed joint. Link names carry `frames`'
/// prefix; the mass and inertia are the asset's.
pub fn urdf(robot: &Robot, frames: &Frames) -> String {
    let g = &robot.geometry;
    let tail = g.length - g.axle_to_nose;
    // The box spans the outline from tail to nose, centred on its length.
    let cx = 0.5 * (g.axle_to_nose - tail);
    let cz = g.wheel_radius.max(0.5 * g.height);
    let i = &robot.inertia;
    let mut u = String::new();
    let name = xml_escape(&robot.name);
    let _ = writeln!(u, "<?xml version=\"1.0\"?>\n<robot name=\"{name}\">");
    let _ = writeln!(
        u,
        "  <link name=\"{}\">\n    <visual>\n      <origin xyz=\"{cx} 0 {cz}\"/>\n      \
         <geometry><box size=\"{} {} {}\"/></geometry>\n    </visual>\n    <inertial>\n      \
         <origin xyz=\"{} {} {}\"/>\n      <mass value=\"{}\"/>\n      \
         <inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"{}\"/>\n    \
         </inertial>\n  </link>",
        frames.name(BASE_FRAME),
        g.length,
        g.width,
        g.height,
        i.com_x,
        i.com_y,
        i.com_z,
        i.mass,
        i.yaw_inertia
    );
    let wheels = [
        (LEFT_WHEEL_JOINT, LEFT_WHEEL_LINK),
        (RIGHT_WHEEL_JOINT, RIGHT_WHEEL_LINK),
    ];
    for (side, (joint, link)) in wheels.into_iter().enumerate() {
        let o = wheel_origin(robot, side);
        let r = robot.wheel_radii()[side];
        let _ = writeln!(
            u,
            "  <link name=\"{}\">\n    <visual>\n      <origin rpy=\"1.5707963267948966 0 0\"/>\n      \
             <geometry><cylinder radius=\"{r}\" length=\"{WHEEL_DRAWN_WIDTH}\"/></geometry>\n    \
             </visual>\n  </link>",
            frames.name(link)
        );
        joint_xml(&mut u, joint, "continuous", frames, link, o);
    }
    let _ = writeln!(
        u,
        "  <link name=\"{}\">\n    <visual>\n      <geometry><sphere radius=\"{CASTER_DRAWN_RADIUS}\"/>\
         </geometry>\n    </visual>\n  </link>",
        frames.name(CASTER_LINK)
    );
    joint_xml(
        &mut u,
        CASTER_JOINT,
        "fixed",
        frames,
        CASTER_LINK,
        caster_origin(robot),
    );
    u.push_str("</robot>\n");
    u
}

/// One `<joint>` from `base_link` to `child` at `o` (a wheel's turns about y).
fn joint_xml(u: &mut String, joint: &str, kind: &str, frames: &Frames, child: &str, o: Vector3) {
    let axis = if kind == "continuous" {
        "\n    <axis xyz=\"0 1 0\"/>"
    } else {
        ""
    };
    let _ = writeln!(
        u,
        "  <joint name=\"{joint}\" type=\"{kind}\">\n    <parent link=\"{}\"/>\n    \
         <child link=\"{}\"/>\n    <origin xyz=\"{} {} {}\"/>{axis}\n  </joint>",
        frames.name(BASE_FRAME),
        frames.name(child),
        o.x,
        o.y,
        o.z
    );
}

/// `&`, `<`, `>` and `"` as XML entities (the asset's name is free text).
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// `joint_states` of a state: both wheels' integrated angles \[rad\] and
/// spin speeds \[rad/s\], left first; no effort.
pub fn joint_state(s: &LiveState, stamp: Time) -> JointState {
    JointState {
        header: Header {
            stamp,
            // ROS leaves a JointState's frame empty: joints are not frames.
            frame_id: String::new(),
        },
        name: vec![LEFT_WHEEL_JOINT.into(), RIGHT_WHEEL_JOINT.into()],
        position: s.wheel_angle.to_vec(),
        velocity: s.wheel_speed.to_vec(),
        effort: Vec::new(),
    }
}

/// The wheels' transforms `base_link` → wheel at their angles, what
/// `robot_state_publisher` would broadcast from `joint_states`, so that rviz
/// draws the wheels turning with no other node.
pub fn wheel_transforms(
    robot: &Robot,
    s: &LiveState,
    stamp: Time,
    frames: &Frames,
) -> Vec<TransformStamped> {
    [LEFT_WHEEL_LINK, RIGHT_WHEEL_LINK]
        .into_iter()
        .enumerate()
        .map(|(side, link)| {
            let (sn, c) = (0.5 * s.wheel_angle[side]).sin_cos();
            fixed(
                stamp,
                frames,
                link,
                wheel_origin(robot, side),
                Quaternion {
                    x: 0.0,
                    y: sn,
                    z: 0.0,
                    w: c,
                },
            )
        })
        .collect()
}

/// `tf_static`: the URDF's fixed joints (`base_link` → caster), latched
/// (transient local) for late joiners.
pub fn static_transforms(robot: &Robot, stamp: Time, frames: &Frames) -> TFMessage {
    TFMessage {
        transforms: vec![fixed(
            stamp,
            frames,
            CASTER_LINK,
            caster_origin(robot),
            Quaternion::from_yaw(0.0),
        )],
    }
}

fn fixed(
    stamp: Time,
    frames: &Frames,
    child: &str,
    translation: Vector3,
    rotation: Quaternion,
) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp,
            frame_id: frames.name(BASE_FRAME),
        },
        child_frame_id: frames.name(child),
        transform: Transform {
            translation,
            rotation,
        },
    }
}

/// `mocap/pose`: a pose sensor's measurement in the world frame, stamped
/// with the instant it was taken (as a motion-capture driver stamps its
/// frames), not the instant it arrives.
pub fn mocap_pose(measured: PlanarPose, taken: Time) -> PoseStamped {
    PoseStamped {
        header: Header {
            stamp: taken,
            frame_id: WORLD_FRAME.to_string(),
        },
        pose: Pose::from(measured),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urdf_names_the_joints_and_places_the_wheels_on_the_axle() {
        let robot = Robot::garcia();
        let f = Frames {
            prefix: "robot1".into(),
        };
        let u = urdf(&robot, &f);
        for needle in [
            "<link name=\"robot1/base_link\">",
            "<joint name=\"left_wheel_joint\" type=\"continuous\">",
            "<joint name=\"right_wheel_joint\" type=\"continuous\">",
            "<child link=\"robot1/left_wheel\"/>",
            "<joint name=\"caster_joint\" type=\"fixed\">",
            "<origin xyz=\"0 0.0889 0.0508\"/>",
            "<origin xyz=\"0 -0.0889 0.0508\"/>",
        ] {
            assert!(u.contains(needle), "{needle} missing from\n{u}");
        }
        assert_eq!(u.matches("<link ").count(), 4);
        assert_eq!(u.matches("<joint ").count(), 3);
        assert!(xml_escape("a<b & \"c\"") == "a&lt;b &amp; &quot;c&quot;");
    }

    #[test]
    fn a_wheel_turned_a_quarter_turn_is_rotated_about_its_axle() {
        let robot = Robot::garcia();
        let s = LiveState {
            t: 0.0,
            truth: PlanarPose::default(),
            odom: PlanarPose::default(),
            v: 0.0,
            omega: 0.0,
            wheel_angle: [std::f64::consts::FRAC_PI_2, -std::f64::consts::PI],
            wheel_speed: [1.0, -2.0],
            commanded: false,
        };
        let tf = wheel_transforms(&robot, &s, Time::default(), &Frames::default());
        // Rotating x by +90° about y gives -z: the unit quaternion's y is sin 45°.
        let q = tf[0].transform.rotation;
        assert!((q.y - 0.5f64.sqrt()).abs() < 1e-15 && (q.w - 0.5f64.sqrt()).abs() < 1e-15);
        assert!((tf[1].transform.rotation.y + 1.0).abs() < 1e-15);
        assert_eq!(tf[1].transform.translation.y, -0.0889);
        let js = joint_state(&s, Time::default());
        assert_eq!(js.name, ["left_wheel_joint", "right_wheel_joint"]);
        assert_eq!(
            (js.position[1], js.velocity[1]),
            (-std::f64::consts::PI, -2.0)
        );
    }
}
