//! Multi-object tracking on the omni view: Kalman filters + Hungarian assignment.

pub mod assign;
pub mod boxmodel;
pub mod heading;
pub mod kalman;
pub mod merge_exit;
pub mod tracker;

pub use assign::{assign, AssignError, Assignment, Hungarian};
pub use kalman::{CvNoise, KalmanCv};
pub use tracker::{Detection, TrackReport, TrackSplit, TrackState, Tracker, TrackerConfig, TrackerError, TrackerUpdate};
