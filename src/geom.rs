//! Points, rectangles and angles shared by every module (pixels or metres as the caller says).

use serde::{Deserialize, Serialize};

/// A 2-D point (image pixels unless stated otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point2 {
    pub x: f64,
    pub y: f64,
}

impl Point2 {
    pub fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    pub fn dist(self, o: Point2) -> f64 {
        ((self.x - o.x).powi(2) + (self.y - o.y).powi(2)).sqrt()
    }
}

/// An axis-aligned rectangle: top-left corner (x, y), width w, height h.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Rect {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

impl Rect {
    pub fn new(x: f64, y: f64, w: f64, h: f64) -> Self {
        Self { x, y, w, h }
    }
    /// Smallest rectangle holding both corners.
    pub fn from_corners(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Self { x: x0.min(x1), y: y0.min(y1), w: (x1 - x0).abs(), h: (y1 - y0).abs() }
    }
    pub fn area(&self) -> f64 {
        self.w.max(0.0) * self.h.max(0.0)
    }
    pub fn center(&self) -> Point2 {
        Point2::new(self.x + self.w / 2.0, self.y + self.h / 2.0)
    }
    pub fn right(&self) -> f64 {
        self.x + self.w
    }
    pub fn bottom(&self) -> f64 {
        self.y + self.h
    }
    /// Intersection area with another rectangle (0 when disjoint).
    pub fn intersection_area(&self, o: &Rect) -> f64 {
        let w = self.right().min(o.right()) - self.x.max(o.x);
        let h = self.bottom().min(o.bottom()) - self.y.max(o.y);
        if w <= 0.0 || h <= 0.0 {
            0.0
        } else {
            w * h
        }
    }
    /// Intersection over union; 0 when both are empty.
    pub fn iou(&self, o: &Rect) -> f64 {
        let i = self.intersection_area(o);
        let u = self.area() + o.area() - i;
        if u <= 0.0 {
            0.0
        } else {
            i / u
        }
    }
}

/// A rotated rectangle (e.g. the minimum-area rectangle around a blob).
/// `width` lies along the direction `angle_deg` (image angle: 0 = +x, 90 = +y, i.e. down);
/// `height` is perpendicular to it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RotatedRect {
    pub center: Point2,
    pub width: f64,
    pub height: f64,
    pub angle_deg: f64,
}

impl RotatedRect {
    /// Shorter side.
    pub fn short_side(&self) -> f64 {
        self.width.min(self.height)
    }
    /// Longer side.
    pub fn long_side(&self) -> f64 {
        self.width.max(self.height)
    }
}

/// Azimuth of image point `p` around centre `c`, in degrees in (−180, 180], measured from the image
/// direction `ref_deg` (an image angle: 0 = +x, 90 = +y). Positive towards growing image angle
/// (clockwise on screen, since y points down). The omni angle θ of DESIGN §2 is this with
/// `c` = the fisheye centre and `ref_deg` = the road-normal direction (a calibration value).
pub fn azimuth_deg(p: Point2, c: Point2, ref_deg: f64) -> f64 {
    wrap_deg((p.y - c.y).atan2(p.x - c.x).to_degrees() - ref_deg)
}

/// Wraps an angle in degrees into (−180, 180].
pub fn wrap_deg(a: f64) -> f64 {
    let mut r = a % 360.0;
    if r <= -180.0 {
        r += 360.0;
    } else if r > 180.0 {
        r -= 360.0;
    }
    r
}

/// Signed smallest difference `a − b` in degrees, in (−180, 180].
pub fn angle_diff_deg(a: f64, b: f64) -> f64 {
    wrap_deg(a - b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_deg(180.0), 180.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert_eq!(wrap_deg(540.0), 180.0);
        assert!((wrap_deg(-190.0) - 170.0).abs() < 1e-12);
        assert!((angle_diff_deg(179.0, -179.0) + 2.0).abs() < 1e-12);
    }

    #[test]
    fn iou_of_known_boxes() {
        let a = Rect::new(0.0, 0.0, 10.0, 10.0);
        let b = Rect::new(5.0, 0.0, 10.0, 10.0);
        assert!((a.iou(&b) - 50.0 / 150.0).abs() < 1e-12);
        assert_eq!(a.iou(&Rect::new(20.0, 20.0, 1.0, 1.0)), 0.0);
    }
}
