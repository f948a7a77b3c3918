//! Integration tests: tracking.
