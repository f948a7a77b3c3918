//! PTZ side: scheduler (classify vs follow), actor, PTZ loop.
