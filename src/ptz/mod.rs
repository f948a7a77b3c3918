//! PTZ side: scheduler (classify vs follow), actor, PTZ loop.

pub mod bench;
pub mod foreground;
pub mod scheduler;
pub mod pipeline;
