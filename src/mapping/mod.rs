//! Omni pixel → PTZ pose: lookup table ([`lut`]), zoom law ([`zoom`]), lead ([`lead`]).

pub mod lead;
pub mod lut;
pub mod zoom;
