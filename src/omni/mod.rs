//! The omni loop: background subtraction, blobs, region and per-track vote.

pub mod abl;
pub mod blobs;
pub mod mask_score;
pub mod region;
