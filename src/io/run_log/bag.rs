//! ROS 2 bags in MCAP (`ros2 bag record -s mcap`), read with the `mcap` crate
//! and decoded by [`super::cdr`]: no ROS installation needed.
//!
//! Poses come from `geometry_msgs/msg/PoseStamped` (motion capture) or
//! `nav_msgs/msg/Odometry`; commands from `geometry_msgs/msg/Twist` (a
//! `/cmd_vel`-style topic) or `std_msgs/msg/Float64MultiArray` (`[left, right]`
//! wheel set-points). A topic given by name must exist and have one of these
//! types; without a name, the only topic of a fitting type is taken. Header
//! stamps are used over receive times when the message has a header. A bag
//! garcia-twin wrote says in a metadata record how the robot was moving at
//! its first pose (`start`, as a CSV log's `# start` line); a bag that ends
//! without its footer (a live session killed) is read to its last whole record.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::cdr::{self, FLOAT64_MULTI_ARRAY, ODOMETRY, POSE_STAMPED, TWIST};
use super::{
    Log, LogError, LogSpec, POSITION, SPEED, Timed, TopicRole, WHEEL_SPEED, YAW_RATE, check_log,
    check_series, pair_check,
};
use crate::model::geometry::Pose;

const POSE_TYPES: [&str; 2] = [POSE_STAMPED, ODOMETRY];
const COMMAND_TYPES: [&str; 2] = [TWIST, FLOAT64_MULTI_ARRAY];

/// One topic's messages in file order.
struct Topic {
    schema: String,
    encoding: String,
    /// (receive time [ns], CDR payload).
    messages: Vec<(u64, Vec<u8>)>,
}

/// The `.mcap` file of a bag: the path itself, or the only `.mcap` in a bag directory.
pub fn mcap_file(path: &Path) -> Result<PathBuf, LogError> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let entries = std::fs::read_dir(path)
        .map_err(|e| LogError::new(path, "<bag>", format!("cannot list the bag directory: {e}")))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    match files.len() {
        1 => Ok(files.remove(0)),
        0 => Err(LogError::new(
            path,
            "<bag>",
            "no .mcap file in the bag directory (record with `ros2 bag record -s mcap`)",
        )),
        n => Err(LogError::new(
            path,
            "<bag>",
            format!(
                "{n} .mcap files in the bag directory (split bags are not supported): name one"
            ),
        )),
    }
}

/// The bag's topics, and a warning if it ends without its footer (a live
/// session killed: `ros2 shadow --bag`), read up to its last whole record.
fn topics(
    path: &Path,
    bytes: &[u8],
) -> Result<(BTreeMap<String, Topic>, Option<String>), LogError> {
    // A footerless bag is read to its cut, but a file must at least open as
    // an MCAP file: a junk file would otherwise read as an empty bag.
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(LogError::new(
            path,
            "<file>",
            "not an MCAP file: it does not begin with MCAP's magic bytes",
        ));
    }
    let footerless = !bytes.ends_with(mcap::MAGIC);
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| LogError::new(path, "<file>", format!("not a readable MCAP file: {e}")))?;
    let mut topics: BTreeMap<String, Topic> = BTreeMap::new();
    let mut cut = None;
    for (n, m) in stream.enumerate() {
        let m = match m {
            Ok(m) => m,
            // The tail of a killed writer: keep what came before it.
            Err(e) if footerless => {
                cut = Some(format!(
                    "{}: the bag ends without its footer (its writer was stopped \
                     before closing it: {e}); read the {n} messages before the cut",
                    path.display()
                ));
                break;
            }
            Err(e) => {
                return Err(LogError::new(
                    path,
                    format!("record of message {}", n + 1),
                    format!("corrupt MCAP: {e}"),
                ));
            }
        };
        let ch = &m.channel;
        let t = topics.entry(ch.topic.clone()).or_insert_with(|| Topic {
            schema: ch
                .schema
                .as_ref()
                .map_or_else(String::new, |s| s.name.clone()),
            encoding: ch.message_encoding.clone(),
            messages: Vec::new(),
        });
        t.messages.push((m.log_time, m.data.into_owned()));
    }
    if footerless && cut.is_none() {
        cut = Some(format!(
            "{}: the bag ends without its footer (its writer was stopped before \
             closing it); read its {} messages",
            path.display(),
            topics.values().map(|t| t.messages.len()).sum::<usize>()
        ));
    }
    Ok((topics, cut))
}

/// How the robot was moving at the bag's first pose, if the bag says
/// (garcia-twin's metadata record, [`super::bag_write::METADATA_NAME`]).
fn start_of(path: &Path, bytes: &[u8]) -> Result<Option<super::LogStart>, LogError> {
    use super::bag_write::{METADATA_NAME, METADATA_START};
    let Ok(records) = mcap::read::LinearReader::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    ) else {
        return Ok(None);
    };
    // Top-level records only (chunks are not opened): one per chunk at most.
    for r in records {
        match r {
            Ok(mcap::records::Record::Metadata(m)) if m.name == METADATA_NAME => {
                let Some(v) = m.metadata.get(METADATA_START) else {
                    continue;
                };
                let at = format!("metadata record {METADATA_NAME}, key {METADATA_START}");
                return v
                    .parse()
                    .map(Some)
                    .map_err(|e: String| LogError::new(path, at, e));
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    Ok(None)
}

/// The bag's topics and their types, for messages.
fn listing(topics: &BTreeMap<String, Topic>) -> String {
    topics
        .iter()
        .map(|(k, t)| format!("{k} ({})", t.schema))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The topic named `wanted`, if the bag has it with an accepted type.
fn choose_named<'a>(
    path: &Path,
    topics: &'a BTreeMap<String, Topic>,
    wanted: &str,
    accepted: &[&str],
    role: TopicRole,
) -> Result<(&'a str, &'a Topic), LogError> {
    let (k, t) = topics.get_key_value(wanted).ok_or_else(|| {
        LogError::new(
            path,
            format!("topic {wanted}"),
            format!(
                "no such topic with messages in the bag; it has: {}",
                listing(topics)
            ),
        )
    })?;
    if !accepted.contains(&t.schema.as_str()) {
        return Err(LogError::new(
            path,
            format!("topic {wanted}"),
            format!(
                "has type {}, but {} must be {}",
                t.schema,
                role.what(),
                accepted.join(" or ")
            ),
        ));
    }
    Ok((k.as_str(), t))
}

/// The only topic of an accepted type; several are an error that asks the
/// caller to name one ([`LogError::choose_topic`]).
fn choose_only<'a>(
    path: &Path,
    topics: &'a BTreeMap<String, Topic>,
    accepted: &[&str],
    role: TopicRole,
) -> Result<(&'a str, &'a Topic), LogError> {
    let what = role.what();
    let fits: Vec<_> = topics
        .iter()
        .filter(|(_, t)| accepted.contains(&t.schema.as_str()))
        .collect();
    match fits.as_slice() {
        [(k, t)] => Ok((k.as_str(), *t)),
        [] => Err(LogError::new(
            path,
            "<bag>",
            format!(
                "no topic of {what} ({}); the bag has: {}",
                accepted.join(" or "),
                listing(topics)
            ),
        )),
        many => {
            let names: Vec<&str> = many.iter().map(|(k, _)| k.as_str()).collect();
            let mut e = LogError::new(
                path,
                "<bag>",
                format!("several topics of {what}: {}; choose one", names.join(", ")),
            );
            e.choose_topic = Some(role);
            Err(e)
        }
    }
}

/// Pick the topic named by `wanted` (checking its type), or the only topic of an accepted type.
fn choose<'a>(
    path: &Path,
    topics: &'a BTreeMap<String, Topic>,
    wanted: Option<&str>,
    accepted: &[&str],
    role: TopicRole,
) -> Result<(&'a str, &'a Topic), LogError> {
    let (name, topic) = match wanted {
        Some(w) => choose_named(path, topics, w, accepted, role)?,
        None => choose_only(path, topics, accepted, role)?,
    };
    if topic.encoding != "cdr" {
        return Err(LogError::new(
            path,
            format!("topic {name}"),
            format!(
                "message encoding `{}`, expected `cdr` (ROS 2)",
                topic.encoding
            ),
        ));
    }
    Ok((name, topic))
}

/// A message's place in errors: its index on its topic and its log (receive)
/// time, as `ros2 bag` tools show it (seconds and nanoseconds since the epoch).
fn message_at(topic: &str, i: usize, log_time_ns: u64) -> String {
    format!(
        "message {} on {topic} (log time {}.{:09} s)",
        i + 1,
        log_time_ns / 1_000_000_000,
        log_time_ns % 1_000_000_000
    )
}

/// Largest departure of a quaternion's norm from 1 that passes without a warning.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Orientations off unit norm: how many, the first's index, the extreme norms.
struct OffUnit {
    count: usize,
    first: Option<usize>,
    norms: (f64, f64),
}

/// Decode the pose topic `name`: each message's time \[ns\] (the header
/// stamp, or the receive time if `receive_time`) and pose, and the
/// orientations off unit norm.
fn decode_poses(
    file: &Path,
    name: &str,
    topic: &Topic,
    receive_time: bool,
) -> Result<(Vec<(i128, Pose)>, OffUnit), LogError> {
    // Poses: the header stamp (unless receive times are asked for).
    let decode_pose = if topic.schema == POSE_STAMPED {
        cdr::pose_stamped
    } else {
        cdr::odometry
    };
    let mut raw_poses: Vec<(i128, Pose)> = Vec::with_capacity(topic.messages.len());
    let (mut off_unit, mut first_off, mut norms) = (0usize, None, (f64::INFINITY, 0.0f64));
    for (i, (log_time, data)) in topic.messages.iter().enumerate() {
        let err = |r: String| {
            LogError::new(
                file,
                message_at(name, i, *log_time),
                format!("{}: {r}", topic.schema),
            )
        };
        let m = decode_pose(data).map_err(err)?;
        if let Some(r) = POSITION.check("pose.position.z", m.z) {
            return Err(err(r));
        }
        if (m.quaternion_norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            off_unit += 1;
            first_off.get_or_insert(i);
            norms = (
                norms.0.min(m.quaternion_norm),
                norms.1.max(m.quaternion_norm),
            );
        }
        // i128: a receive time past i64's nanoseconds (year 2262) must not wrap.
        let ns = if receive_time {
            i128::from(*log_time)
        } else {
            i128::from(m.stamp_ns)
        };
        raw_poses.push((ns, m.pose));
    }
    let off = OffUnit {
        count: off_unit,
        first: first_off,
        norms,
    };
    Ok((raw_poses, off))
}

/// Decode and check the command topic `name`: Twist and Float64MultiArray
/// have no header, so each at its receive time, `rel` of it in log time.
fn decode_commands(
    file: &Path,
    name: &str,
    topic: &Topic,
    rel: impl Fn(i128) -> f64,
    max_gap: f64,
) -> Result<Vec<Timed<[f64; 2]>>, LogError> {
    let cmd_at = |i: usize, log_time: u64| message_at(name, i, log_time);
    let mut commands = Vec::with_capacity(topic.messages.len());
    for (i, (log_time, data)) in topic.messages.iter().enumerate() {
        let v = if topic.schema == TWIST {
            cdr::twist(data)
        } else {
            cdr::wheel_array(data)
        }
        .map_err(|r| LogError::new(file, cmd_at(i, *log_time), format!("{}: {r}", topic.schema)))?;
        commands.push(Timed {
            t: rel(i128::from(*log_time)),
            value: v,
        });
    }
    let check = if topic.schema == TWIST {
        pair_check(["linear.x", "angular.z"], [SPEED, YAW_RATE])
    } else {
        pair_check(["data[left]", "data[right]"], [WHEEL_SPEED, WHEEL_SPEED])
    };
    check_series(file, &commands, check, max_gap, |i| {
        cmd_at(i, topic.messages[i].0)
    })?;
    Ok(commands)
}

/// Read and check a bag.
pub fn read(path: &Path, spec: &LogSpec) -> Result<Log, LogError> {
    let file = mcap_file(path)?;
    let bytes = std::fs::read(&file)
        .map_err(|e| LogError::new(&file, "<file>", format!("cannot read the bag: {e}")))?;
    let (topics, cut) = topics(&file, &bytes)?;
    let pose_wanted = spec.pose_topic.as_deref();
    let (pose_name, pose_topic) =
        choose(&file, &topics, pose_wanted, &POSE_TYPES, TopicRole::Poses)?;
    let cmd_wanted = spec.command_topic.as_deref();
    let (cmd_name, cmd_topic) = choose(
        &file,
        &topics,
        cmd_wanted,
        &COMMAND_TYPES,
        TopicRole::Commands,
    )?;
    let pose_at = |i: usize, log_time: u64| message_at(pose_name, i, log_time);
    let (raw_poses, off) = decode_poses(&file, pose_name, pose_topic, spec.receive_time)?;
    let Some(&(t0, _)) = raw_poses.first() else {
        return Err(LogError::new(
            &file,
            format!("topic {pose_name}"),
            "no messages",
        ));
    };
    let rel = |ns: i128| (ns - t0) as f64 * 1e-9;
    let poses: Vec<Timed<Pose>> = raw_poses
        .iter()
        .map(|&(ns, p)| Timed {
            t: rel(ns),
            value: p,
        })
        .collect();
    let pose_times = |i: usize| pose_at(i, pose_topic.messages[i].0);
    let pose_check = |p: &Pose| {
        POSITION
            .check("pose.position.x", p.x)
            .or_else(|| POSITION.check("pose.position.y", p.y))
    };
    check_series(&file, &poses, pose_check, spec.max_gap(), pose_times)?;
    let commands = decode_commands(&file, cmd_name, cmd_topic, rel, spec.max_gap())?;
    let (wheels, twist) = if cmd_topic.schema == TWIST {
        (None, Some(commands))
    } else {
        (Some(commands), None)
    };
    let mut warnings: Vec<String> = cut.into_iter().collect();
    if let Some(i) = off.first {
        warnings.push(format!(
            "{}: {} of {} orientations on {pose_name} are not unit quaternions \
             (norm from {} to {}, first at {}); the reader normalises them",
            file.display(),
            off.count,
            poses.len(),
            crate::io::run_log::show_fixed(off.norms.0, 4),
            crate::io::run_log::show_fixed(off.norms.1, 4),
            pose_at(i, pose_topic.messages[i].0)
        ));
    }
    let mut log = Log {
        source: path.to_path_buf(),
        poses,
        wheels,
        twist,
        ticks: None,
        start: start_of(&file, &bytes)?.unwrap_or(super::LogStart::Auto),
        time_origin: t0 as f64 * 1e-9,
        warnings,
    };
    check_log(&mut log, &file, spec.max_gap())?;
    Ok(log)
}
