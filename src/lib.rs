//! garcia-twin: a digital twin of the Acroname Garcia (2,0) robot and of the
//! maneuvering controller of Reyes-Báez, Rodríguez-Cortés and Velasco-Villa.

pub mod arena;
pub mod atomic_file;
pub mod calibrate;
pub mod cli;
pub mod compare;
pub mod controller;
pub mod csv;
pub mod date;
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
