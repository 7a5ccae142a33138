//! spinoff: rate-offset-free tilt from rotating gyros.
//!
//! Implements the second-difference method of JP2016-161361A (see
//! `METHOD.md`): a gyro spun at a constant rate about an axis orthogonal to
//! its sensing axis; the second difference of its angle over half and one
//! full rotation period cancels angle offset and rate offset exactly, leaving
//! the deflection θx, θz of the spin axis.
//!
//! Data flow: [`manifest`] + [`npy`] → [`recording::Recording`] →
//! [`plan::Plan`] per gyro → a backend's [`stats::RevStats`] per revolution →
//! the shared f64 [`solve`] → outputs.
#![deny(missing_docs)]

pub mod allan;
pub mod backend;
pub mod batch;
pub mod bench;
pub mod demo;
pub mod earth;
pub mod error;
pub mod identity;
pub mod import;
pub mod manifest;
pub mod memory;
pub mod npy;
pub mod output;
pub mod phase;
pub mod plan;
pub mod process;
pub mod progress;
pub mod recording;
pub mod sim;
pub mod solve;
pub mod stats;
pub mod theta;
pub mod timestamps;
pub mod uncertainty;

pub use error::{Error, Result};
