//! A ROS 2 bag writer for the tests: MCAP through the `mcap` crate's writer,
//! CDR payloads by an encoder of its own (little endian, each field aligned by
//! hand from the end of the 4-byte encapsulation header), independent of
//! garcia-twin's decoder. Every message remembers where each field's bytes
//! are, so that a test can overwrite one field or cut the payload before it.

use std::collections::BTreeMap;
use std::path::Path;

pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
pub const TWIST: &str = "geometry_msgs/msg/Twist";
pub const FLOAT64_MULTI_ARRAY: &str = "std_msgs/msg/Float64MultiArray";

/// The width of a field in the payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    F64,
    U32,
}

/// One message of a bag, with the byte offset of each named field.
#[derive(Debug, Clone)]
pub struct Msg {
    pub topic: String,
    pub schema: &'static str,
    /// Receive time [ns since the epoch].
    pub log_time: u64,
    pub data: Vec<u8>,
    pub fields: Vec<(String, usize, Kind)>,
}

impl Msg {
    fn field(&self, name: &str) -> (usize, Kind) {
        self.fields
            .iter()
            .find(|f| f.0 == name)
            .map(|f| (f.1, f.2))
            .unwrap_or_else(|| panic!("no field {name} in {}", self.schema))
    }

    /// Overwrite an f64 field.
    pub fn set_f64(&mut self, name: &str, v: f64) {
        let (at, kind) = self.field(name);
        assert_eq!(kind, Kind::F64, "{name}");
        self.data[at..at + 8].copy_from_slice(&v.to_le_bytes());
    }

    /// Overwrite a 32-bit field (`sec` is an i32, `nanosec` a u32: the same bytes).
    pub fn set_u32(&mut self, name: &str, v: u32) {
        let (at, kind) = self.field(name);
        assert_eq!(kind, Kind::U32, "{name}");
        self.data[at..at + 4].copy_from_slice(&v.to_le_bytes());
    }

    /// Cut the payload just before a field.
    pub fn cut_before(&mut self, name: &str) {
        let (at, _) = self.field(name);
        self.data.truncate(at);
    }

    /// Names of the fields, in payload order.
    pub fn field_names(&self) -> Vec<String> {
        self.fields.iter().map(|f| f.0.clone()).collect()
    }
}

/// A CDR encoder that records field offsets.
struct W {
    buf: Vec<u8>,
    fields: Vec<(String, usize, Kind)>,
}

impl W {
    fn new() -> Self {
        Self {
            buf: vec![0, 1, 0, 0],
            fields: Vec::new(),
        }
    }
    fn pad(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    fn u32(&mut self, name: &str, v: u32) {
        self.pad(4);
        self.fields
            .push((name.to_string(), self.buf.len(), Kind::U32));
        self.buf.extend(v.to_le_bytes());
    }
    fn f64(&mut self, name: &str, v: f64) {
        self.pad(8);
        self.fields
            .push((name.to_string(), self.buf.len(), Kind::F64));
        self.buf.extend(v.to_le_bytes());
    }
    fn string(&mut self, name: &str, s: &str) {
        self.u32(name, s.len() as u32 + 1);
        self.buf.extend(s.as_bytes());
        self.buf.push(0);
    }
    fn done(self, topic: &str, schema: &'static str, log_time: u64) -> Msg {
        Msg {
            topic: topic.to_string(),
            schema,
            log_time,
            data: self.buf,
            fields: self.fields,
        }
    }
}

/// A `geometry_msgs/msg/PoseStamped` stamped `stamp_ns`, received at `log_time`.
pub fn pose_stamped(
    topic: &str,
    log_time: u64,
    stamp_ns: u64,
    position: [f64; 3],
    q: [f64; 4],
) -> Msg {
    let mut w = W::new();
    w.u32("header.stamp.sec", (stamp_ns / 1_000_000_000) as u32);
    w.u32("header.stamp.nanosec", (stamp_ns % 1_000_000_000) as u32);
    w.string("header.frame_id", "world");
    for (k, v) in ["x", "y", "z"].iter().zip(position) {
        w.f64(&format!("pose.position.{k}"), v);
    }
    for (k, v) in ["x", "y", "z", "w"].iter().zip(q) {
        w.f64(&format!("pose.orientation.{k}"), v);
    }
    w.done(topic, POSE_STAMPED, log_time)
}

/// A `geometry_msgs/msg/Twist` (v, 0, 0), (0, 0, ω).
pub fn twist(topic: &str, log_time: u64, v: f64, omega: f64) -> Msg {
    let mut w = W::new();
    for (k, x) in ["x", "y", "z"].iter().zip([v, 0.0, 0.0]) {
        w.f64(&format!("linear.{k}"), x);
    }
    for (k, x) in ["x", "y", "z"].iter().zip([0.0, 0.0, omega]) {
        w.f64(&format!("angular.{k}"), x);
    }
    w.done(topic, TWIST, log_time)
}

/// A `std_msgs/msg/Float64MultiArray` `[left, right]` (no layout dimensions).
pub fn wheels(topic: &str, log_time: u64, left: f64, right: f64) -> Msg {
    let mut w = W::new();
    w.u32("layout.dim", 0);
    w.u32("layout.data_offset", 0);
    w.u32("data.size", 2);
    w.f64("data[left]", left);
    w.f64("data[right]", right);
    w.done(topic, FLOAT64_MULTI_ARRAY, log_time)
}

/// The quaternion of a rotation `psi` about z.
pub fn yaw_quaternion(psi: f64) -> [f64; 4] {
    [0.0, 0.0, (psi / 2.0).sin(), (psi / 2.0).cos()]
}

/// Write `msgs` (in this order) as an MCAP file, one channel per topic.
pub fn write(path: &Path, msgs: &[Msg]) {
    let file = std::fs::File::create(path).unwrap();
    let mut out = mcap::WriteOptions::new()
        .compression(None)
        .profile("ros2")
        .create(std::io::BufWriter::new(file))
        .unwrap();
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    for (seq, m) in msgs.iter().enumerate() {
        let id = match channels.get(&m.topic) {
            Some(&id) => id,
            None => {
                let schema = out.add_schema(m.schema, "ros2msg", b"").unwrap();
                let id = out
                    .add_channel(schema, &m.topic, "cdr", &BTreeMap::new())
                    .unwrap();
                channels.insert(m.topic.clone(), id);
                id
            }
        };
        out.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq as u32,
                log_time: m.log_time,
                publish_time: m.log_time,
            },
            &m.data,
        )
        .unwrap();
    }
    out.finish().unwrap();
}

/// An epoch time of a bag's first message [ns] (2023-11-14).
pub const T0_NS: u64 = 1_700_000_000_000_000_000;

/// A robot on an arc, v = 0.2 m/s and ω = 0.5 rad/s from the origin: poses on
/// `/mocap` at 100 Hz stamped 3 ms before they are received, Twist commands
/// on `/cmd_vel` at 50 Hz, for `seconds`; quaternions scaled by `q_scale`.
pub fn arc(seconds: f64, q_scale: f64) -> Vec<Msg> {
    arc_with(seconds, q_scale, |t| twist("/cmd_vel", t, 0.2, 0.5))
}

/// [`arc`] with its commands as wheel set-points on `/wheels` (r = 0.05 m, B = 0.2 m).
pub fn arc_wheels(seconds: f64) -> Vec<Msg> {
    // v ∓ ω B / 2 over r.
    arc_with(seconds, 1.0, |t| wheels("/wheels", t, 3.0, 5.0))
}

fn arc_with(seconds: f64, q_scale: f64, command: impl Fn(u64) -> Msg) -> Vec<Msg> {
    let (v, omega) = (0.2, 0.5);
    let mut msgs = Vec::new();
    let n = (seconds * 100.0).round() as u64;
    for k in 0..=n {
        let t = k as f64 * 0.01;
        if k % 2 == 0 {
            msgs.push(command(T0_NS + k * 10_000_000));
        }
        let psi = omega * t;
        let (x, y) = (v / omega * psi.sin(), v / omega * (1.0 - psi.cos()));
        let q = yaw_quaternion(psi).map(|c| c * q_scale);
        let stamp = T0_NS + k * 10_000_000;
        msgs.push(pose_stamped(
            "/mocap",
            stamp + 3_000_000,
            stamp,
            [x, y, 0.05],
            q,
        ));
    }
    msgs
}
