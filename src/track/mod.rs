//! Multi-object tracking on the omni view: Kalman filters + Hungarian assignment.
