//! Mask clean-up (opening, closing), connected components and per-blob geometry.

use crate::geom::{Point2, Rect, RotatedRect};

/// One connected foreground region of a cleaned mask.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    /// Pixel count of the silhouette.
    pub area: u32,
    /// Mean of the pixel centres (pixel (i, j) has centre (i + 0.5, j + 0.5)).
    pub centroid: Point2,
    /// Upright bounding rectangle in pixel-edge coordinates (a single pixel at (i, j) is
    /// `Rect { x: i, y: j, w: 1, h: 1 }`).
    pub bbox: Rect,
    /// Minimum-area rotated rectangle around the silhouette (pixel-edge coordinates).
    pub min_rect: RotatedRect,
    /// Convex hull of the silhouette's pixel corners, counter-clockwise on screen; lets callers
    /// measure extents along any direction (e.g. radial) without the pixel list.
    pub hull: Vec<Point2>,
}
