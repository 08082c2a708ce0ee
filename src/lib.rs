//! garcia-twin: a digital twin of the Acroname Garcia (2,0) robot and of the
//! maneuvering controller of Reyes-Báez, Rodríguez-Cortés and Velasco-Villa.

pub mod arena;
pub mod error;
pub mod geometry;
pub mod plant;
pub mod record;
pub mod robot;
pub mod schedule;
pub mod trace;
