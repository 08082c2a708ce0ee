//! The input/output layer: files in and out of a run. Rerun recordings
//! (`rrd`), recorded runs of the real robot as CSV logs and ROS 2 bags
//! (`run_log`), the ROS 2 bridge (`ros2`), the trace's CSV writer (`trace_csv`), SVG figures, generated
//! Markdown tables, civil dates, and files written atomically. It imports the
//! simulation, model and base layers.

pub mod atomic_file;
pub mod date;
pub mod figure;
pub mod markdown;
pub mod ros2;
pub mod rrd;
pub mod run_log;
pub mod trace_csv;
