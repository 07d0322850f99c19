//! Scene geometry: the analytic base surfaces every technique approximates.

pub mod surface;
