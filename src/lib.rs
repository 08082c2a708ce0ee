//! garcia-twin: a digital twin of the Acroname Garcia (2,0) robot and of the
//! maneuvering controller of Reyes-Báez, Rodríguez-Cortés and Velasco-Villa.

pub mod error;
pub mod interrupt;
pub mod io;
pub mod model;
pub mod sim;
pub mod studies;
// The command line's doc comments are clap's `--help` text, where units in
// brackets (`[s]`) and placeholders (`out/<scenario>-<model>.rrd`) are plain
// text: escaping them for rustdoc would print the backslashes in `--help`.
#[allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]
pub mod cli;

/// The examples of docs/library.md, compiled and run as doctests so that the
/// chapter stays in step with the API.
#[cfg(doctest)]
#[doc = include_str!("../docs/library.md")]
pub struct LibraryChapter;
