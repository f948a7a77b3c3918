//! The PTZ driver trait and its implementations.
