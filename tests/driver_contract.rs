//! Integration tests: driver_contract.
