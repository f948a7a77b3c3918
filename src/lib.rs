//! hybridcam — a hybrid omnidirectional + PTZ camera system for road scenes.
//!
//! # Architecture
//! A fixed fisheye ("omni") camera detects, tracks and first-classifies every moving object
//! ([`omni`], [`track`], [`classify`]); a PTZ camera is steered ([`mapping`], [`ptz`], [`driver`])
//! onto objects to classify them again from a close side view and to follow objects of a chosen
//! class. [`sim`] is a simulated road site seen by both cameras, used by tests, the demo, training
//! and calibration; [`eval`] holds the metrics.
//!
//! # Conventions
//! - Degrees in every interface (radians only inside maths).
//! - Pan grows clockwise seen from above, tilt grows upwards, 0 tilt = horizontal.
//! - Image pixels: origin top-left, x right, y down; pixel centres at integer + 0.5 is *not* used:
//!   pixel (i, j) covers [i, i+1) x [j, j+1) and its centre is (i + 0.5, j + 0.5).
//! - World frame: metres, z up, ground plane z = 0; the road runs along the world x axis.
//! - Times in seconds since the run started (the simulated clock in simulation).
//! - Errors: one documented error enum per module that can fail (`thiserror`); `anyhow` only in
//!   `main.rs`.

pub mod app;
pub mod calib;
pub mod class;
pub mod classify;
pub mod clock;
pub mod config;
pub mod dashboard;
pub mod driver;
pub mod eval;
pub mod geom;
pub mod image;
pub mod lockstep;
pub mod mapping;
pub mod omni;
pub mod settings;
pub mod ptz;
pub mod record;
pub mod sim;
pub mod source;
pub mod track;
pub mod video;
