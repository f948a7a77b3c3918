//! Ground truth per frame, and its two export formats (JSON lines, MOT Challenge text).

use crate::class::ObjectClass;
use crate::driver::PtzPose;
use crate::geom::Rect;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// Everything true about one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// Frame index, from 0.
    pub frame: u64,
    pub time_s: f64,
    /// Mid-exposure pose of the PTZ frame rendered for this frame, if one was.
    pub ptz_pose: Option<PtzPose>,
    pub objects: Vec<ObjectTruth>,
}

/// One object in one frame. Bounding boxes are tight boxes of the object's visible pixels in the
/// camera's object-id buffer (pixel (i, j) covers [i, i+1) x [j, j+1), so a one-pixel object has
/// w = h = 1); `None` when no pixel of it is visible in that view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectTruth {
    /// Unique for the run, never reused.
    pub id: u32,
    pub class: ObjectClass,
    /// Ground point under the object's centre, metres.
    pub world: [f64; 3],
    pub velocity: [f64; 3],
    /// Length, width, height of the object, metres.
    pub size_m: [f64; 3],
    pub omni_bbox: Option<Rect>,
    /// Visible pixels in the omni view.
    pub omni_pixels: u32,
    /// Visible pixels / pixels the object would cover in the omni view with nothing in front
    /// of it (0 when outside the image circle).
    pub visible_fraction: f64,
    /// Omni angle θ of the visible pixels' centroid (DESIGN §2), degrees.
    pub omni_theta_deg: Option<f64>,
    /// From the PTZ frame rendered for this frame (its mid-exposure pose), if any.
    pub ptz_bbox: Option<Rect>,
    pub ptz_visible_fraction: f64,
}

impl FrameTruth {
    /// One JSON object on one line (no trailing newline).
    pub fn to_json_line(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string(self)
    }

    /// MOT Challenge lines for the omni view: `frame,id,x,y,w,h,1,-1,-1,-1` with frames counted
    /// from 1 and boxes in this crate's pixel frame (left and top edges, 0-based); only objects
    /// with visible pixels.
    pub fn mot_lines(&self) -> String {
        let mut s = String::new();
        for o in &self.objects {
            if let Some(b) = o.omni_bbox {
                let _ = writeln!(s, "{},{},{},{},{},{},1,-1,-1,-1", self.frame + 1, o.id, b.x, b.y, b.w, b.h);
            }
        }
        s
    }
}

/// Converts inclusive pixel bounds to a [`Rect`].
pub fn bounds_rect((x0, y0, x1, y1): (u32, u32, u32, u32)) -> Rect {
    Rect::new(x0 as f64, y0 as f64, (x1 - x0 + 1) as f64, (y1 - y0 + 1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mot_lines_skip_invisible_objects_and_count_frames_from_one() {
        let o = |id, bbox| ObjectTruth {
            id,
            class: ObjectClass::Car,
            world: [0.0; 3],
            velocity: [0.0; 3],
            size_m: [4.5, 1.8, 1.45],
            omni_bbox: bbox,
            omni_pixels: 0,
            visible_fraction: 0.0,
            omni_theta_deg: None,
            ptz_bbox: None,
            ptz_visible_fraction: 0.0,
        };
        let t = FrameTruth { frame: 0, time_s: 0.0, ptz_pose: None, objects: vec![o(3, Some(bounds_rect((10, 20, 14, 20)))), o(4, None)] };
        assert_eq!(t.mot_lines(), "1,3,10,20,5,1,1,-1,-1,-1\n");
        let back: FrameTruth = serde_json::from_str(&t.to_json_line().unwrap()).unwrap();
        assert_eq!(back, t);
    }
}
