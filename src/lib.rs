//! garcia-twin: a digital twin of the Acroname Garcia (2,0) robot and of the
//! maneuvering controller of Reyes-Báez, Rodríguez-Cortés and Velasco-Villa.

pub mod arena;
pub mod atomic_file;
pub mod calibrate;
// The command line's doc comments are clap's `--help` text, where units in
// brackets (`[s]`) and placeholders (`out/<scenario>-<model>.rrd`) are plain
// text: escaping them for rustdoc would print the backslashes in `--help`.
#[allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]
pub mod cli;
pub mod compare;
pub mod controller;
pub mod csv;
pub mod date;
pub mod document;
pub mod error;
pub mod experiment;
pub mod figure;
pub mod geometry;
pub mod interrupt;
pub mod log;
pub mod markdown;
pub mod metrics;
pub mod open_loop;
pub mod path;
pub mod plant;
pub mod profile;
pub mod record;
pub mod registry;
pub mod replay;
pub mod robot;
pub mod scenario;
pub mod schedule;
pub mod sensor;
pub mod sim;
pub mod sweep;
pub mod trace;
pub mod validate;

/// The examples of docs/library.md, compiled and run as doctests so that the
/// chapter stays in step with the API.
#[cfg(doctest)]
#[doc = include_str!("../docs/library.md")]
pub struct LibraryChapter;
