//! The simulated road site seen by both cameras.
