//! Integration tests: classifiers.
