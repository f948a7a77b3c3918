//! The omni loop: background subtraction, blobs, region and per-track vote.

pub mod abl;
pub mod bench;
pub mod bgs_eval;
pub mod blobs;
pub mod mask_score;
pub mod pipeline;
pub mod region;
