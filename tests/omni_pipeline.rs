//! Integration tests: omni_pipeline.
