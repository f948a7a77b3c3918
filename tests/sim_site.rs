//! Integration tests: sim_site.
