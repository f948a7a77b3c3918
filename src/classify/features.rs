//! Shape features of one omni blob (DESIGN §2): area, elongation and the height/width ratio.
//!
//! In a fisheye looking down, an upright object stands along the radial direction from the image
//! centre, so its "height" is the radial extent. [`HwMode::ImageAxes`] is the paper's upright
//! bounding box; [`HwMode::Radial`] measures the hull along the radial / tangential directions.

use crate::geom::Point2;
use crate::omni::blobs::Blob;
use serde::{Deserialize, Serialize};

/// How the height/width ratio of a blob is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HwMode {
    /// H/W of the upright (image-axis) bounding box, as in the paper.
    ImageAxes,
    /// H = hull extent along the radial direction (fisheye centre → centroid), W = along the
    /// tangential direction.
    Radial,
}

impl HwMode {
    /// Name used in files and on the CLI.
    pub fn name(self) -> &'static str {
        match self {
            HwMode::ImageAxes => "image_axes",
            HwMode::Radial => "radial",
        }
    }
}

/// The kNN features of a blob, in the order the kNN model stores them: the paper's three shape
/// features plus where the blob is. In a fisheye image the apparent size of an object depends on
/// its distance from the image centre (a van in the far lane covers the pixels of a car in the
/// near lane), so `radius` lets the vote compare objects with samples seen at a similar place.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShapeFeatures {
    /// Pixel count of the silhouette.
    pub area: f64,
    /// 1 − S/L of the minimum-area rotated rectangle (0 = square, → 1 = a line).
    pub elongation: f64,
    /// Height / width ratio (see [`HwMode`]).
    pub hw: f64,
    /// Distance of the blob's centroid from the fisheye centre, px.
    pub radius: f64,
}

impl ShapeFeatures {
    /// `[area, elongation, hw, radius]` — the kNN feature vector.
    pub fn to_array(self) -> [f64; 4] {
        [self.area, self.elongation, self.hw, self.radius]
    }
}

/// Below this distance (px) from the fisheye centre the radial direction is undefined and
/// [`HwMode::Radial`] falls back to the image axes (the blob sits under the camera).
const MIN_RADIUS_PX: f64 = 1e-6;

/// Shape features of `blob`; `fisheye_center` is only used by [`HwMode::Radial`].
/// Widths are clamped to ≥ 1 px so a degenerate blob never divides by zero.
pub fn shape_features(blob: &Blob, fisheye_center: Point2, mode: HwMode) -> ShapeFeatures {
    let long = blob.min_rect.long_side();
    let elongation = if long > 0.0 { 1.0 - blob.min_rect.short_side() / long } else { 0.0 };
    let (h, w) = match mode {
        HwMode::ImageAxes => (blob.bbox.h, blob.bbox.w),
        HwMode::Radial => radial_extents(blob, fisheye_center),
    };
    let radius = blob.centroid.dist(fisheye_center);
    ShapeFeatures { area: blob.area as f64, elongation, hw: h.max(0.0) / w.max(1.0), radius }
}

/// (radial extent, tangential extent) of the blob's hull; image axes (bbox) when the hull is
/// empty or the centroid is at the fisheye centre.
fn radial_extents(blob: &Blob, c: Point2) -> (f64, f64) {
    let (dx, dy) = (blob.centroid.x - c.x, blob.centroid.y - c.y);
    let r = dx.hypot(dy);
    if r < MIN_RADIUS_PX || blob.hull.is_empty() {
        return (blob.bbox.h, blob.bbox.w);
    }
    let (ux, uy) = (dx / r, dy / r); // radial unit vector
    let (tx, ty) = (-uy, ux); // tangential unit vector
    let mut rad = (f64::INFINITY, f64::NEG_INFINITY);
    let mut tan = (f64::INFINITY, f64::NEG_INFINITY);
    for p in &blob.hull {
        let a = p.x * ux + p.y * uy;
        let b = p.x * tx + p.y * ty;
        rad = (rad.0.min(a), rad.1.max(a));
        tan = (tan.0.min(b), tan.1.max(b));
    }
    (rad.1 - rad.0, tan.1 - tan.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{Rect, RotatedRect};

    /// A solid w x h rectangle blob with top-left (x, y), axis-aligned.
    fn rect_blob(x: f64, y: f64, w: f64, h: f64) -> Blob {
        Blob {
            area: (w * h) as u32,
            centroid: Point2::new(x + w / 2.0, y + h / 2.0),
            bbox: Rect::new(x, y, w, h),
            min_rect: RotatedRect {
                center: Point2::new(x + w / 2.0, y + h / 2.0),
                width: w,
                height: h,
                angle_deg: 0.0,
            },
            hull: vec![
                Point2::new(x, y),
                Point2::new(x, y + h),
                Point2::new(x + w, y + h),
                Point2::new(x + w, y),
            ],
        }
    }

    /// A `len` (along angle `deg`) x `wid` rectangle centred at `c`, as a blob with the upright
    /// bbox of its corners.
    fn rotated_blob(c: Point2, len: f64, wid: f64, deg: f64) -> Blob {
        let (s, co) = deg.to_radians().sin_cos();
        let corners: Vec<Point2> = [(-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (1.0, -1.0)]
            .iter()
            .map(|&(a, b)| {
                let (u, v) = (a * len / 2.0, b * wid / 2.0);
                Point2::new(c.x + u * co - v * s, c.y + u * s + v * co)
            })
            .collect();
        let (x0, x1) = corners.iter().fold((f64::MAX, f64::MIN), |m, p| (m.0.min(p.x), m.1.max(p.x)));
        let (y0, y1) = corners.iter().fold((f64::MAX, f64::MIN), |m, p| (m.0.min(p.y), m.1.max(p.y)));
        Blob {
            area: (len * wid) as u32,
            centroid: c,
            bbox: Rect::from_corners(x0, y0, x1, y1),
            min_rect: RotatedRect { center: c, width: len, height: wid, angle_deg: deg },
            hull: corners,
        }
    }

    #[test]
    fn upright_10x20_rectangle() {
        let b = rect_blob(100.0, 50.0, 10.0, 20.0);
        let f = shape_features(&b, Point2::new(0.0, 0.0), HwMode::ImageAxes);
        assert_eq!(f.area, 200.0);
        assert!((f.elongation - 0.5).abs() < 1e-12);
        assert!((f.hw - 2.0).abs() < 1e-12);
        // Straight below the centre the radial direction is +y: radial H/W = image H/W.
        let below = shape_features(&b, Point2::new(105.0, 0.0), HwMode::Radial);
        assert!((below.hw - 2.0).abs() < 1e-12, "{}", below.hw);
        // Straight right of the centre the radial direction is +x: H and W swap.
        let right = shape_features(&b, Point2::new(0.0, 60.0), HwMode::Radial);
        assert!((right.hw - 0.5).abs() < 1e-12, "{}", right.hw);
    }

    #[test]
    fn radial_rectangle_at_45_degrees() {
        // A 30 (radial) x 10 (tangential) object at 45° below-right of the centre.
        let centre = Point2::new(200.0, 200.0);
        let c = Point2::new(300.0, 300.0);
        let b = rotated_blob(c, 30.0, 10.0, 45.0);
        let radial = shape_features(&b, centre, HwMode::Radial);
        assert!((radial.hw - 3.0).abs() < 1e-9, "{}", radial.hw);
        // Its upright bbox is a square (both extents (30+10)/√2), so the paper's R is 1.
        let image = shape_features(&b, centre, HwMode::ImageAxes);
        assert!((image.hw - 1.0).abs() < 1e-9, "{}", image.hw);
        assert!((radial.elongation - (1.0 - 10.0 / 30.0)).abs() < 1e-12);
    }

    #[test]
    fn degenerate_blobs_do_not_divide_by_zero() {
        let mut b = rect_blob(5.0, 5.0, 1.0, 1.0);
        b.min_rect.width = 0.0;
        b.min_rect.height = 0.0;
        b.bbox.w = 0.0;
        let f = shape_features(&b, b.centroid, HwMode::Radial); // centroid at the centre
        assert_eq!(f.elongation, 0.0);
        assert!(f.hw.is_finite());
        b.hull.clear();
        assert!(shape_features(&b, Point2::new(0.0, 0.0), HwMode::Radial).hw.is_finite());
    }
}
