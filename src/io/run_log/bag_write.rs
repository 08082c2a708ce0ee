//! ROS 2 bags in MCAP written by garcia-twin, as `ros2 bag record -s mcap`
//! writes them: profile `ros2`, one `ros2msg` schema per message type (the
//! `.msg` text, then each type it uses after a line of 80 `=` and
//! `MSG: pkg/Type`), channels in `cdr` with their `offered_qos_profiles`,
//! payloads from [`super::cdr_encode`]. A bag of a finished run is written
//! under a temporary name, synced and renamed when finished
//! ([`crate::io::atomic_file::Staged`]). A live session's bag
//! ([`BagWriter::create_streaming`]) is written under its final name in whole
//! chunks, each written at once when [`BagWriter::flush`]ed: killed (SIGKILL,
//! a power cut), it ends at its last whole chunk, without summary and footer,
//! and readers that read an MCAP front to back (garcia-twin's `replay`, the
//! `mcap` Python reader's non-seeking reader, `mcap recover`) take every
//! message up to there; [`super::bag`] says so in a warning.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context as _, anyhow};

use crate::io::atomic_file::Staged;

/// `geometry_msgs/msg/Vector3Stamped`: what `twin/divergence` carries.
pub const VECTOR3_STAMPED: &str = "geometry_msgs/msg/Vector3Stamped";
/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";

const SEPARATOR: &str =
    "================================================================================";

/// The `.msg` definitions (comments and constants left out), by `pkg/Type`.
const DEFINITIONS: [(&str, &str); 15] = [
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
    (
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    (
        "geometry_msgs/Quaternion",
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ),
    (
        "geometry_msgs/Pose",
        "Point position\nQuaternion orientation\n",
    ),
    ("geometry_msgs/Twist", "Vector3  linear\nVector3  angular\n"),
    (
        "geometry_msgs/PoseStamped",
        "std_msgs/Header header\nPose pose\n",
    ),
    (
        "geometry_msgs/PoseWithCovariance",
        "Pose pose\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/TwistWithCovariance",
        "Twist twist\nfloat64[36] covariance\n",
    ),
    (
        "nav_msgs/Odometry",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
         geometry_msgs/TwistWithCovariance twist\n",
    ),
    (
        "geometry_msgs/Transform",
        "Vector3 translation\nQuaternion rotation\n",
    ),
    (
        "geometry_msgs/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    ),
    (
        "tf2_msgs/TFMessage",
        "geometry_msgs/TransformStamped[] transforms\n",
    ),
    (
        "sensor_msgs/JointState",
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n\
         float64[] effort\n",
    ),
];

/// `Vector3Stamped` is not in the table above: it is one line on top of two.
const VECTOR3_STAMPED_DEF: &str = "std_msgs/Header header\nVector3 vector\n";

fn definition(name: &str) -> Option<&'static str> {
    if name == "geometry_msgs/Vector3Stamped" {
        return Some(VECTOR3_STAMPED_DEF);
    }
    DEFINITIONS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, d)| *d)
}

/// The types a definition's fields name, as `pkg/Type` (relative names
/// are in the definition's own package; primitives are skipped).
fn field_types(pkg: &str, def: &str) -> Vec<String> {
    def.lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(|t| t.split('[').next().unwrap_or(t))
        .filter(|t| t.chars().next().is_some_and(char::is_uppercase) || t.contains('/'))
        .map(|t| {
            if t.contains('/') {
                t.to_string()
            } else {
                format!("{pkg}/{t}")
            }
        })
        .collect()
}

/// The `ros2msg` schema text of `ty` (`pkg/msg/Type`): its definition, then
/// every type it uses, depth first, each once.
pub fn schema_text(ty: &str) -> anyhow::Result<String> {
    let short = ty.replacen("/msg/", "/", 1);
    let top = definition(&short).ok_or_else(|| anyhow!("no definition of {ty}"))?;
    let mut text = top.to_string();
    let mut done = vec![short.clone()];
    let pkg = |n: &str| n.split('/').next().unwrap_or("").to_string();
    let mut todo: Vec<String> = field_types(&pkg(&short), top).into_iter().rev().collect();
    // Bounded: each type is expanded once and the table is finite.
    while let Some(n) = todo.pop() {
        if done.contains(&n) {
            continue;
        }
        let d = definition(&n).ok_or_else(|| anyhow!("no definition of {n} (used by {ty})"))?;
        text.push_str(&format!("{SEPARATOR}\nMSG: {n}\n{d}"));
        todo.extend(field_types(&pkg(&n), d).into_iter().rev());
        done.push(n);
    }
    Ok(text)
}

/// The QoS a topic was offered with, in `rosbag2`'s YAML: reliable, volatile,
/// keep last (the ROS default; `tf` and the others alike).
const OFFERED_QOS: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  \
    deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    \
    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    \
    nsec: 854775807\n  avoid_ros_namespace_conventions: false";

/// A bag being written: add messages with [`BagWriter::write`], then
/// [`BagWriter::finish`] it; dropped unfinished, its temporary file goes.
pub struct BagWriter {
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    /// The temporary file, renamed into place when finished; None when
    /// streaming under the final name.
    staged: Option<Staged>,
    target: std::path::PathBuf,
    /// Channel id of each topic.
    channels: BTreeMap<String, u16>,
    sequence: u32,
}

impl BagWriter {
    /// Start a bag at `target` (written at a temporary name until finished).
    pub fn create(target: &Path) -> anyhow::Result<Self> {
        let staged = Staged::new(target)?;
        let temp = staged.temp_path().to_path_buf();
        Self::open(target, &temp, Some(staged))
    }

    /// Start a live session's bag at `target`, under its final name: each
    /// [`BagWriter::flush`] writes a whole chunk, so that a killed session
    /// leaves a bag readable to its last flush (see the module doc).
    pub fn create_streaming(target: &Path) -> anyhow::Result<Self> {
        Self::open(target, target, None)
    }

    fn open(target: &Path, file: &Path, staged: Option<Staged>) -> anyhow::Result<Self> {
        let f = File::create(file).with_context(|| format!("cannot create {}", file.display()))?;
        // No seeking: a chunk is built in memory and written whole, so that
        // the file never holds a chunk with a placeholder length.
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("garcia-twin ", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .disable_seeking(true)
            .create(BufWriter::new(f))
            .with_context(|| format!("cannot write the bag {}", target.display()))?;
        Ok(Self {
            mcap: Some(mcap),
            staged,
            target: target.to_path_buf(),
            channels: BTreeMap::new(),
            sequence: 0,
        })
    }

    fn mcap(&mut self) -> &mut mcap::Writer<BufWriter<File>> {
        self.mcap.as_mut().expect("not finished")
    }

    fn channel(&mut self, topic: &str, ty: &str) -> anyhow::Result<u16> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let text = schema_text(ty)?;
        let m = self.mcap();
        let schema = m.add_schema(ty, "ros2msg", text.as_bytes())?;
        let meta = BTreeMap::from([("offered_qos_profiles".to_string(), OFFERED_QOS.to_string())]);
        let id = m.add_channel(schema, topic, "cdr", &meta)?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// One message of type `ty` (`pkg/msg/Type`) on `topic`, received at
    /// `log_time_ns`; `cdr` is its payload.
    pub fn write(
        &mut self,
        topic: &str,
        ty: &str,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> anyhow::Result<()> {
        let channel_id = self.channel(topic, ty)?;
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let target = self.target.display().to_string();
        self.mcap()
            .write_to_known_channel(&header, cdr)
            .with_context(|| format!("cannot write the bag {target}"))
    }

    /// A metadata record `name` holding `entries` (MCAP's `Metadata`; `ros2
    /// bag` ignores names it does not know).
    pub fn metadata(&mut self, name: &str, entries: &[(&str, &str)]) -> anyhow::Result<()> {
        let target = self.target.display().to_string();
        let m = mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        };
        self.mcap()
            .write_metadata(&m)
            .with_context(|| format!("cannot write the bag {target}"))
    }

    /// Write out the chunk in progress (a live session flushes now and then).
    pub fn flush(&mut self) -> anyhow::Result<()> {
        let target = self.target.display().to_string();
        self.mcap()
            .flush()
            .with_context(|| format!("cannot write the bag {target}"))
    }

    /// Write the summary and footer, sync, and rename into place.
    pub fn finish(mut self) -> anyhow::Result<()> {
        let target = self.target.display().to_string();
        let err = || format!("cannot write the bag {target}");
        let mut m = self.mcap.take().expect("finished once");
        m.finish().with_context(err)?;
        let f = m
            .into_inner()
            .into_inner()
            .map_err(|e| e.into_error())
            .with_context(err)?;
        f.sync_all().with_context(err)?;
        match self.staged.take() {
            Some(s) => s.commit(),
            None => Ok(()),
        }
    }
}

/// The joints of `joint_states`, `[left, right]` (the URDF's wheel joints).
pub const WHEEL_JOINTS: [&str; 2] = ["left_wheel_joint", "right_wheel_joint"];

/// The name of garcia-twin's metadata record in a bag.
pub const METADATA_NAME: &str = "garcia_twin";
/// Its key saying how the robot was moving at the bag's first pose
/// (`rest`, `moving`, `auto`: the CSV log's `# start = …` line).
pub const METADATA_START: &str = "start";

/// When the measurements used at each controller update were taken: the
/// sensor's last firing at or before the update, less its latency (the
/// sensor reports the true pose of `delay` steps before it fires; before
/// that much history the pose of step 0 stands in). \[ns\] per sample.
fn capture_ns(
    sc: &crate::sim::scenario::Scenario,
    samples: &[crate::sim::trace::Sample],
) -> anyhow::Result<Vec<i64>> {
    let clock = sc.clock();
    let ticker = crate::model::clock::Ticker::new(clock, sc.sensor.rate_hz)
        .map_err(|e| anyhow!("sensor.rate_hz: {e}"))?;
    let dt = clock.dt();
    let delay = (sc.sensor.latency / dt).round() as u64;
    // A firing is at most one sensor period (in steps) before any step.
    let per = (1.0 / (sc.sensor.rate_hz * dt)).ceil() as u64 + 1;
    Ok(samples
        .iter()
        .map(|s| {
            let k = (s.t() / dt).round().max(0.0) as u64;
            let fired = (k.saturating_sub(per)..=k)
                .rev()
                .find(|&j| ticker.fires(j))
                .unwrap_or(0);
            (fired.saturating_sub(delay) as f64 * dt * 1e9).round() as i64
        })
        .collect())
}

/// Write a scenario run as a bag (see docs/ros2.md): per controller update,
/// `/cmd_vel` (the (v, ω) sent), `/odom` and `/tf` (the encoder odometry,
/// odom → base_link), `/ground_truth/pose`, and `/joint_states` (the twin's
/// wheel speeds and their angles, integrated at the update rate), stamped
/// and logged at the update's simulated time, from 0; `/mocap/pose`, the
/// pose sensor's measurement the controller used, logged at the update and
/// stamped when it was taken (the sensor's latency earlier, as a
/// motion-capture driver and `ros2 sim` stamp it), once per measurement. A
/// metadata record says the run started at rest, so that `replay` starts
/// there as it does from `run --log`'s `# start = rest`.
pub fn write_run(
    path: &Path,
    sc: &crate::sim::scenario::Scenario,
    samples: &[crate::sim::trace::Sample],
) -> anyhow::Result<()> {
    use super::cdr::{ODOMETRY, POSE_STAMPED, TWIST};
    use super::cdr_encode as enc;
    use crate::io::ros2::{BASE_FRAME, ODOM_FRAME, WORLD_FRAME};
    let mut bag = BagWriter::create(path)?;
    bag.metadata(
        METADATA_NAME,
        &[(METADATA_START, super::LogStart::Rest.name())],
    )?;
    let rows = super::run_rows(sc, samples);
    let taken = capture_ns(sc, samples)?;
    let mut last_taken = None;
    let (r, b) = (sc.controller_wheel_radius, sc.controller_wheel_separation);
    let mut angle = [0.0; 2];
    let mut last_t = 0.0;
    for ((s, row), &taken) in samples.iter().zip(&rows).zip(&taken) {
        let (ns, log) = (s.t_ns, s.t_ns.max(0) as u64);
        bag.write(
            "/cmd_vel",
            TWIST,
            log,
            &enc::twist(row.twist[0], row.twist[1]),
        )?;
        let (odom, odom_msg) = odometry_message(sc, s, [r, b]);
        bag.write("/odom", ODOMETRY, log, &odom_msg)?;
        bag.write(
            "/tf",
            TF_MESSAGE,
            log,
            &enc::tf(ns, ODOM_FRAME, BASE_FRAME, odom),
        )?;
        if last_taken.is_none_or(|l| taken > l) {
            let pose = enc::pose_stamped(taken, WORLD_FRAME, s.measured);
            bag.write("/mocap/pose", POSE_STAMPED, log, &pose)?;
            last_taken = Some(taken);
        }
        bag.write(
            "/ground_truth/pose",
            POSE_STAMPED,
            log,
            &enc::pose_stamped(ns, WORLD_FRAME, s.pose),
        )?;
        if let Some(w) = &s.wheels {
            let dt = s.t() - last_t;
            for (a, sp) in angle.iter_mut().zip(w.speed) {
                *a += sp * dt;
            }
            let j = enc::joint_state(ns, &WHEEL_JOINTS, &angle, &w.speed);
            bag.write("/joint_states", JOINT_STATE, log, &j)?;
        }
        last_t = s.t();
    }
    bag.finish()
}

/// A run row's `/odom`: the odometry pose relative to the start (the true
/// pose for a plant without odometry) and the wheels' unicycle speeds with
/// the controller's r and B (`rb`), or the body's for a plant without
/// wheels; returned with its CDR message.
fn odometry_message(
    sc: &crate::sim::scenario::Scenario,
    s: &crate::sim::trace::Sample,
    rb: [f64; 2],
) -> (crate::model::geometry::Pose, Vec<u8>) {
    use super::cdr_encode as enc;
    use crate::io::ros2::{BASE_FRAME, ODOM_FRAME, ODOM_POSE_COVARIANCE, ODOM_TWIST_COVARIANCE};
    let odom = crate::model::geometry::relative_to(sc.initial_pose, s.odometry.unwrap_or(s.pose));
    let [v, omega] = match &s.wheels {
        Some(w) => crate::sim::controller::unicycle_speeds(w.speed, rb[0], rb[1]),
        None => [
            s.velocity[0] * s.pose.psi.cos() + s.velocity[1] * s.pose.psi.sin(),
            s.control.omega,
        ],
    };
    let fields = enc::OdometryFields {
        child: BASE_FRAME,
        pose: odom,
        v,
        omega,
        pose_covariance: ODOM_POSE_COVARIANCE,
        twist_covariance: ODOM_TWIST_COVARIANCE,
    };
    (odom, enc::odometry(s.t_ns, ODOM_FRAME, &fields))
}
