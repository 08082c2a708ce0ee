//! The parts of the Rerun SDK the recordings use, under the names the
//! `rerun` umbrella crate gives them (`rerun::archetypes::Scalars`,
//! `rerun::Color`, …): its re-exports of `re_sdk`, `re_sdk_types` and
//! `re_chunk_store` (rerun 0.36's `src/sdk.rs` and `src/lib.rs`).
//!
//! Why not the umbrella crate: `rerun` always builds the data-platform
//! client (`re_redap_client`, `re_auth`, `re_entity_db`, `re_query`) and,
//! through `ehttp` and `ureq`, the aws-lc TLS stack, which writing `.rrd`
//! files and streaming to a local viewer over plain `rerun+http` never use:
//! 46 crates, 366 s of the 2,930 s of CPU of a clean build with them on this
//! 2-core machine (`cargo build --release --timings`, docs/speed.md).

pub use re_chunk_store::{ChunkStore, ChunkStoreConfig};
pub use re_sdk::log::TimeColumn;
pub use re_sdk::*;
pub use re_sdk_types::archetypes::Scalars;
pub use re_sdk_types::components::{Color, TextLogLevel};
pub use re_sdk_types::datatypes::{Angle, Quaternion, RotationAxisAngle};
pub use re_sdk_types::{archetypes, components, datatypes};
