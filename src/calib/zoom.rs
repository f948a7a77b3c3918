//! Zoom-law calibration (filled in below).
