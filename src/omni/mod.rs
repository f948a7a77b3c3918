//! The omni loop: background subtraction, blobs, region and per-track vote.

pub mod blobs;
