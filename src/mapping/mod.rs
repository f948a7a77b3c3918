//! Omni pixel → PTZ pose: lookup table, zoom law, lead.
