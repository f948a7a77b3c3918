//! The one integration-test binary (as ripgrep does): each module is one area of the system.

mod driver_contract;
mod onvif;
mod sim_site;
mod omni_pipeline;
mod tracking;
mod classifiers;
mod cli;
mod service;
mod browser;
mod ptz_side;
mod sources;
mod real_site;
