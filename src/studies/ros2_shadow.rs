//! `ros2 shadow`: a live twin beside a real robot ([`Shadow`]). Each period
//! it takes the robot's commands and measured poses that arrived, steps the
//! twin, publishes `twin/odom` and, at the end of each window,
//! `twin/divergence`; a divergence past a threshold is an alarm, warned about
//! (rate limited) and counted. The session goes as it runs to an `.rrd`
//! (flushed every 250 ms, readable after a kill; each window's divergence
//! under `plots/divergence/{position,heading}`) and, if asked, to a bag
//! (a whole chunk written every second under its final name: after a kill
//! it is readable to its last second, see [`BagWriter::create_streaming`]).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::io::ros2::msg::{Header, Time, Vector3};
use crate::io::ros2::shadow_node::{
    MeasuredPose, ShadowBridge, ShadowBridgeConfig, Vector3Stamped,
};
use crate::io::ros2::{Frames, WORLD_FRAME};
use crate::io::run_log::bag_write::{BagWriter, VECTOR3_STAMPED};
use crate::io::run_log::cdr::{ODOMETRY, POSE_STAMPED, TWIST};
use crate::io::run_log::cdr_encode as enc;
use crate::sim::scenario::Scenario;
use crate::sim::shadow::{Divergence, Shadow, ShadowConfig};
use crate::sim::trace::{ControlSignals, Event, EventKind, Sample};

/// The shadow's period \[Hz\]: twice a 50 Hz `cmd_vel`, near a mocap's rate.
pub const RATE_HZ: f64 = 100.0;

/// Most messages of one topic taken in one period (a flood waits).
pub const MAX_PER_PERIOD: usize = 256;

/// Alarms are warned about at most once in this much time \[s\]; the
/// others are counted, and the next warning says how many.
pub const ALARM_WARN_INTERVAL_S: f64 = 5.0;

/// Divergences kept for the end report's percentiles (the newest).
const KEPT: usize = 100_000;

/// How a shadow runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowOptions {
    pub bridge: ShadowBridgeConfig,
    pub shadow: ShadowConfig,
    /// Stop after this much time \[s\] (None: until stopped).
    pub duration: Option<f64>,
    /// The session's recording.
    pub rrd: Option<PathBuf>,
    /// The session's bag: the robot's commands and poses, the twin's odometry and divergence.
    pub bag: Option<PathBuf>,
}

/// What a session saw.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct ShadowReport {
    /// Wall-clock time of the session \[s\].
    pub wall_seconds: f64,
    /// Commands taken, and ignored (non-finite, undecodable).
    pub commands: u64,
    pub bad_commands: u64,
    /// Measured poses taken, and ignored.
    pub poses: u64,
    pub bad_poses: u64,
    /// Windows completed, and of them alarms.
    pub windows: u64,
    pub alarms: u64,
    /// Robot-clock stamp of the first alarm \[s\].
    pub first_alarm_stamp: Option<f64>,
    /// Each window's divergence: `[stamp s, position m, heading rad]` (the newest 100 000).
    pub divergences: Vec<[f64; 3]>,
    /// Did a signal end the session?
    pub interrupted: bool,
}

/// The sinks of a session and the warning state.
struct Session<'a> {
    bridge: ShadowBridge,
    bag: Option<BagWriter>,
    rrd: Option<crate::io::rrd::Recorder>,
    warn: &'a mut dyn FnMut(&str),
    last_warn: Option<f64>,
    unwarned: u64,
    frames: Frames,
    /// The bag's topic of the measured poses (the subscribed one, absolute).
    pose_topic: String,
}

/// Nanoseconds since the Unix epoch.
fn wall_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// Seconds of a stamp.
fn seconds(t: Time) -> f64 {
    f64::from(t.sec) + f64::from(t.nanosec) * 1e-9
}

/// The absolute name of `topic` under `namespace` (as DDS resolves it).
fn bag_topic(namespace: &str, topic: &str) -> String {
    if topic.starts_with('/') {
        return topic.to_string();
    }
    format!("{}/{topic}", namespace.trim_end_matches('/'))
}

/// Run the shadow until `opts.duration` has passed or `stop` is set.
pub fn run(
    scenario: &Scenario,
    opts: &ShadowOptions,
    stop: &AtomicBool,
    warn: &mut dyn FnMut(&str),
) -> anyhow::Result<ShadowReport> {
    let mut shadow = Shadow::new(scenario, opts.shadow)?;
    let clock = scenario.clock();
    let per_period = clock.steps_in(1.0 / RATE_HZ).max(1);
    let period = per_period as f64 * clock.dt();
    let periods = opts
        .duration
        .map_or(u64::MAX, |d| (d / period).ceil().max(0.0) as u64);
    let rrd = match &opts.rrd {
        Some(f) => {
            let meta = crate::io::rrd::scenario_meta(scenario, crate::sim::PlantKind::Twin);
            let sinks = [crate::io::rrd::Sink::File(f.clone())];
            Some(crate::io::rrd::Recorder::create_shadow(&meta, &sinks)?)
        }
        None => None,
    };
    let bag = opts
        .bag
        .as_deref()
        .map(BagWriter::create_streaming)
        .transpose()?;
    let mut s = Session {
        bridge: ShadowBridge::new(&opts.bridge)?,
        bag,
        rrd,
        warn,
        last_warn: None,
        unwarned: 0,
        frames: Frames {
            prefix: opts.bridge.namespace.trim_start_matches('/').to_string(),
        },
        pose_topic: bag_topic(&opts.bridge.namespace, &opts.bridge.pose_topic),
    };
    let mut rep = ShadowReport::default();
    let wall0 = Instant::now();
    // Bounded by `periods` (with a duration) and by the stop flag.
    for k in 0..periods {
        if stop.load(Ordering::Relaxed) {
            rep.interrupted = true;
            break;
        }
        s.commands(&mut shadow, &mut rep)?;
        shadow.step(per_period);
        s.poses(&mut shadow, &mut rep, opts.shadow)?;
        s.publish_twin(&shadow, k)?;
        if k % (RATE_HZ as u64) == 0
            && let Some(b) = &mut s.bag
        {
            b.flush()?;
        }
        let due = wall0 + Duration::from_secs_f64(shadow.live().t());
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    rep.wall_seconds = wall0.elapsed().as_secs_f64();
    s.finish(&rep, (shadow.live().t() * 1e9).round() as i64)?;
    Ok(rep)
}

impl Session<'_> {
    /// Take the commands that arrived (the last one wins), into the bag too.
    fn commands(&mut self, shadow: &mut Shadow, rep: &mut ShadowReport) -> anyhow::Result<()> {
        for m in self.bridge.take_commands(MAX_PER_PERIOD) {
            let taken = m.and_then(|tw| {
                shadow
                    .command(tw.linear.x, tw.angular.z)
                    .map(|()| tw)
                    .map_err(|e| e.to_string())
            });
            match taken {
                Ok(tw) => {
                    rep.commands += 1;
                    if let Some(b) = &mut self.bag {
                        let data = enc::twist(tw.linear.x, tw.angular.z);
                        b.write("/cmd_vel", TWIST, wall_ns().max(0) as u64, &data)?;
                    }
                }
                Err(e) => {
                    rep.bad_commands += 1;
                    if rep.bad_commands <= 10 {
                        (self.warn)(&e);
                    }
                }
            }
        }
        Ok(())
    }

    /// Take the measured poses that arrived; publish each window's divergence.
    fn poses(
        &mut self,
        shadow: &mut Shadow,
        rep: &mut ShadowReport,
        cfg: ShadowConfig,
    ) -> anyhow::Result<()> {
        for m in self.bridge.take_poses(MAX_PER_PERIOD) {
            let Ok(MeasuredPose { pose: m, twist }) = m else {
                rep.bad_poses += 1;
                continue;
            };
            let q = m.pose.orientation;
            let (p, o) = (
                m.pose.position,
                crate::io::run_log::cdr::normalised([q.x, q.y, q.z, q.w]),
            );
            let (Ok((q, _)), true) = (o, p.x.is_finite() && p.y.is_finite()) else {
                rep.bad_poses += 1;
                continue;
            };
            let psi = crate::model::geometry::quaternion_yaw(q[0], q[1], q[2], q[3]);
            let pose = crate::model::geometry::Pose::new(p.x, p.y, psi);
            let stamp = seconds(m.header.stamp);
            rep.poses += 1;
            if let Some(b) = &mut self.bag {
                let ns = (stamp * 1e9).round() as i64;
                let (topic, log) = (&self.pose_topic, wall_ns().max(0) as u64);
                match twist {
                    None => {
                        let data = enc::pose_stamped(ns, &m.header.frame_id, pose);
                        b.write(topic, POSE_STAMPED, log, &data)?;
                    }
                    Some([v, omega]) => {
                        let fields = enc::OdometryFields {
                            child: &self.frames.name(crate::io::ros2::BASE_FRAME),
                            pose,
                            v,
                            omega,
                            pose_covariance: crate::io::ros2::ODOM_POSE_COVARIANCE,
                            twist_covariance: crate::io::ros2::ODOM_TWIST_COVARIANCE,
                        };
                        let data = enc::odometry(ns, &m.header.frame_id, &fields);
                        b.write(topic, ODOMETRY, log, &data)?;
                    }
                }
            }
            if let Some(d) = shadow.measured(stamp, pose) {
                self.divergence(&d, rep, cfg, shadow)?;
            }
        }
        Ok(())
    }
}

impl Session<'_> {
    /// One window's end: publish, record, count, and warn of an alarm
    /// (at most once per [`ALARM_WARN_INTERVAL_S`]).
    fn divergence(
        &mut self,
        d: &Divergence,
        rep: &mut ShadowReport,
        cfg: ShadowConfig,
        shadow: &Shadow,
    ) -> anyhow::Result<()> {
        let stamp = Time::from_seconds(d.stamp);
        let msg = Vector3Stamped {
            header: Header {
                stamp,
                frame_id: WORLD_FRAME.to_string(),
            },
            vector: Vector3 {
                x: d.position,
                y: d.heading,
                z: d.horizon,
            },
        };
        self.bridge.publish_divergence(msg)?;
        if let Some(b) = &mut self.bag {
            let ns = (d.stamp * 1e9).round() as i64;
            let data = enc::vector3_stamped(ns, WORLD_FRAME, [d.position, d.heading, d.horizon]);
            b.write(
                "/twin/divergence",
                VECTOR3_STAMPED,
                wall_ns().max(0) as u64,
                &data,
            )?;
        }
        if let Some(r) = &mut self.rrd {
            // The horizon's stamp on the twin's clock (the recording's).
            let now = shadow.live().t();
            let t = shadow.robot_time().map_or(now, |rt| d.stamp + now - rt);
            r.divergence((t * 1e9).round() as i64, d.position, d.heading);
        }
        rep.windows += 1;
        if rep.divergences.len() >= KEPT {
            rep.divergences.remove(0);
        }
        rep.divergences.push([d.stamp, d.position, d.heading]);
        if !d.alarm {
            return Ok(());
        }
        rep.alarms += 1;
        rep.first_alarm_stamp.get_or_insert(d.stamp);
        let text = format!(
            "divergence alarm {}: {:.1} mm, {:.1} mrad at the {:.2} s horizon \
             (thresholds {:.1} mm, {:.1} mrad)",
            rep.alarms,
            d.position * 1e3,
            d.heading * 1e3,
            d.horizon,
            cfg.threshold_m * 1e3,
            cfg.threshold_rad * 1e3
        );
        if let Some(r) = &mut self.rrd {
            let t_ns = (shadow.live().t() * 1e9).round() as i64;
            r.event(&Event::note(t_ns, EventKind::Warning, text.clone()));
        }
        if self
            .last_warn
            .is_some_and(|t| d.stamp - t < ALARM_WARN_INTERVAL_S)
        {
            self.unwarned += 1;
            return Ok(());
        }
        let more = match std::mem::take(&mut self.unwarned) {
            0 => String::new(),
            n => format!(" ({n} more since the last warning)"),
        };
        (self.warn)(&format!("t = {:.3} s: {text}{more}", d.stamp));
        self.last_warn = Some(d.stamp);
        Ok(())
    }

    /// Publish `twin/odom` (the re-anchored twin, in the measured poses'
    /// frame) and record the period.
    fn publish_twin(&mut self, shadow: &Shadow, k: u64) -> anyhow::Result<()> {
        let (p, st) = shadow.prediction_now();
        let stamp_s = shadow.robot_time();
        let stamp = stamp_s.map_or_else(|| Time::from_nanos(wall_ns()), Time::from_seconds);
        let mut s = st;
        s.odom = p;
        let mut o = crate::io::ros2::odometry(&s, stamp, &self.frames);
        o.header.frame_id = WORLD_FRAME.to_string();
        o.child_frame_id = self.frames.name("twin/base_link");
        if let Some(b) = &mut self.bag {
            let ns = (seconds(stamp) * 1e9).round() as i64;
            let fields = enc::OdometryFields {
                child: &o.child_frame_id,
                pose: p,
                v: st.v,
                omega: st.omega,
                pose_covariance: crate::io::ros2::ODOM_POSE_COVARIANCE,
                twist_covariance: crate::io::ros2::ODOM_TWIST_COVARIANCE,
            };
            let data = enc::odometry(ns, WORLD_FRAME, &fields);
            b.write("/twin/odom", ODOMETRY, wall_ns().max(0) as u64, &data)?;
        }
        self.bridge.publish_odom(o)?;
        if let Some(r) = &mut self.rrd {
            let measured = shadow.last_measured().map_or(p, |(_, m)| m);
            r.push(&Sample {
                step: k,
                t_ns: (st.t * 1e9).round() as i64,
                pose: p,
                velocity: [st.v * p.psi.cos(), st.v * p.psi.sin()],
                measured,
                odometry: None,
                control: ControlSignals {
                    v: st.v,
                    omega: st.omega,
                    reference: measured,
                    ..ControlSignals::default()
                },
                wheels: None,
            });
        }
        Ok(())
    }

    /// Close the bag and the recording (with their footers).
    fn finish(self, rep: &ShadowReport, t_ns: i64) -> anyhow::Result<()> {
        if let Some(mut r) = self.rrd {
            let text = format!("{} windows, {} alarms", rep.windows, rep.alarms);
            r.event(&Event::note(t_ns, EventKind::End, text));
            r.finish()?;
        }
        if let Some(b) = self.bag {
            b.finish()?;
        }
        Ok(())
    }
}

/// The `q`-quantile (0 to 1) of `v` by the nearest rank; NaN if empty.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let i = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    s[i]
}
