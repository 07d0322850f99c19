//! Error metrics: how far a technique's output is from the ground truth.
//!
//! Conventions: images are compared as the 8-bit sRGB bytes a technique
//! writes (shading happens in linear and is encoded before any metric, see
//! `crate::lighting`); masks are row-major `bool`s, `true` where a pixel
//! counts (for example an interior mask that drops silhouette pixels, which
//! per-pixel techniques on a flat base polygon cannot produce).

pub mod cost;
pub mod geometry;
pub mod image;

pub use self::image::{
    FlipStats, ImageComparison, ImageMetrics, MetricsError, PIXELS_PER_DEGREE, compare,
};
