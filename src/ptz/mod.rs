//! PTZ side: scheduler (classify vs follow), actor, PTZ loop.

pub mod bench;
pub mod entry;
pub mod follow_guard;
pub mod foreground;
pub mod hybrid_route;
pub mod identity_watch;
pub mod scheduler;
pub mod pipeline;
pub mod track_motion;
