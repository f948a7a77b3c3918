//! Rendering runs to files (videos, ground truth) and the contact sheet of the README.

use super::{SimError, Simulator};
use crate::class::ObjectClass;
use crate::driver::sim::PtzMechanics;
use crate::driver::PtzPose;
use crate::image::BgrImage;
use crate::video::{self, Codec, VideoFileWriter};
use super::scenario::Scenario;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

/// What `hybridcam sim render` asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Simulated seconds to render.
    pub seconds: f64,
    pub out_dir: PathBuf,
    /// CSV of timed PTZ commands `t_s,pan_deg,tilt_deg,zoom` (header optional, `#` comments);
    /// `None`: the PTZ stays at its home pose.
    pub ptz_path: Option<PathBuf>,
    /// Show a progress bar (only when stderr is a terminal).
    pub progress: bool,
}

/// What a render wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    pub frames: u64,
    pub omni_video: PathBuf,
    pub ptz_video: PathBuf,
    pub truth_jsonl: PathBuf,
    pub omni_mot: PathBuf,
    /// Distinct objects visible in the omni view at least once.
    pub objects_seen: usize,
}

/// One timed PTZ command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathEntry {
    pub t_s: f64,
    pub pose: PtzPose,
}

/// Reads a PTZ path CSV; times must not decrease, zoom must lie in `zoom_range`, tilt in ±90°.
pub fn read_ptz_path(path: &Path, zoom_range: (f64, f64)) -> Result<Vec<PathEntry>, SimError> {
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.to_path_buf(), source })?;
    let mut out: Vec<PathEntry> = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let err = |message: String| SimError::PtzPath { path: path.to_path_buf(), line: k + 1, message };
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() || (out.is_empty() && line.starts_with(|c: char| c.is_ascii_alphabetic())) {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 4 {
            return Err(err(format!("expected 4 fields t_s,pan_deg,tilt_deg,zoom, got {}", fields.len())));
        }
        let mut v = [0.0; 4];
        for (i, (f, name)) in fields.iter().zip(["t_s", "pan_deg", "tilt_deg", "zoom"]).enumerate() {
            v[i] = f.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| err(format!("{name}: {f:?} is not a number")))?;
        }
        if let Some(prev) = out.last() {
            if v[0] < prev.t_s {
                return Err(err(format!("t_s {} is before the previous entry's {}", v[0], prev.t_s)));
            }
        }
        if !(-90.0..=90.0).contains(&v[2]) {
            return Err(err(format!("tilt_deg {} is outside [-90, 90]", v[2])));
        }
        if !(zoom_range.0..=zoom_range.1).contains(&v[3]) {
            return Err(err(format!("zoom {} is outside [{}, {}]", v[3], zoom_range.0, zoom_range.1)));
        }
        out.push(PathEntry { t_s: v[0], pose: PtzPose::new(v[1], v[2], v[3]) });
    }
    Ok(out)
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io { path: path.to_path_buf(), source }
}

/// Renders `opts.seconds` of the scenario: `omni.avi`, `ptz.avi` (the PTZ following the path
/// through the simulated driver's mechanics, so it moves with latency and speed limits and its
/// frames blur while it moves), `truth.jsonl` (one [`super::truth::FrameTruth`] per line) and
/// `omni_gt.txt` (MOT Challenge).
pub fn render_to_dir(scenario: Scenario, opts: &RenderOptions) -> Result<RenderSummary, SimError> {
    let dir = &opts.out_dir;
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let path = match &opts.ptz_path {
        Some(p) => read_ptz_path(p, (scenario.ptz.zoom_min, scenario.ptz.zoom_max))?,
        None => Vec::new(),
    };
    let exposure = scenario.imaging.exposure_s;
    let home = scenario.ptz_home();
    let mut mech = PtzMechanics::new(scenario.ptz_dynamics(), home, -exposure)?;
    let mut sim = Simulator::new(scenario)?;
    let frames = (opts.seconds * sim.fps()).round().max(0.0) as u64;
    let names = ["omni.avi", "ptz.avi", "truth.jsonl", "omni_gt.txt"].map(|n| dir.join(n));
    let (ow, oh) = (sim.omni_camera().width, sim.omni_camera().height);
    let (pw, ph) = (sim.ptz_rig().width, sim.ptz_rig().height);
    let mut omni_avi = VideoFileWriter::create(&names[0], ow, oh, sim.fps(), Codec::Mjpg)?;
    let mut ptz_avi = VideoFileWriter::create(&names[1], pw, ph, sim.fps(), Codec::Mjpg)?;
    let file = |p: &PathBuf| std::fs::File::create(p).map(std::io::BufWriter::new).map_err(io_err(p));
    let (mut truth_f, mut mot_f) = (file(&names[2])?, file(&names[3])?);
    let bar = (opts.progress && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(frames);
        b.set_style(
            indicatif::ProgressStyle::with_template("rendering {bar:40} {pos}/{len} frames, {per_sec}, eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let (mut omni, mut ptz) = (BgrImage::new(ow, oh), BgrImage::new(pw, ph));
    let mut seen = std::collections::BTreeSet::new();
    let mut next_cmd = 0;
    for _ in 0..frames {
        let t = sim.time_s();
        while next_cmd < path.len() && path[next_cmd].t_s <= t + exposure / 2.0 {
            mech.command(path[next_cmd].pose, path[next_cmd].t_s);
            next_cmd += 1;
        }
        let (open, close) = sim.exposure_poses(&mut mech);
        sim.render_omni(&mut omni);
        sim.render_ptz(open, close, &mut ptz);
        omni_avi.write(&omni)?;
        ptz_avi.write(&ptz)?;
        let truth = sim.truth();
        let line = truth.to_json_line().map_err(|source| SimError::Json { frame: truth.frame, source })?;
        writeln!(truth_f, "{line}").map_err(io_err(&names[2]))?;
        mot_f.write_all(truth.mot_lines().as_bytes()).map_err(io_err(&names[3]))?;
        seen.extend(truth.objects.iter().filter(|o| o.omni_bbox.is_some()).map(|o| o.id));
        sim.step();
        if let Some(b) = &bar {
            b.inc(1);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    omni_avi.finish()?;
    ptz_avi.finish()?;
    truth_f.flush().map_err(io_err(&names[2]))?;
    mot_f.flush().map_err(io_err(&names[3]))?;
    let [omni_video, ptz_video, truth_jsonl, omni_mot] = names;
    Ok(RenderSummary { frames, omni_video, ptz_video, truth_jsonl, omni_mot, objects_seen: seen.len() })
}

/// A PTZ close-up of one object on the contact sheet.
struct CloseUp {
    class: ObjectClass,
    image: BgrImage,
    zoom: f64,
}

/// Aims the PTZ at object `id` and zooms until it fills about 80 % of the frame; returns the
/// frame if the object is seen whole and hardly occluded.
fn close_up(sim: &mut Simulator, id: u32) -> Option<(BgrImage, f64)> {
    let obj = sim.objects().iter().find(|o| o.id == id)?;
    let target = (obj.min + obj.max) / 2.0;
    let (pan, tilt) = sim.ptz_rig().aim(&target);
    let mut img = BgrImage::new(0, 0);
    let mut pose = PtzPose::new(pan, tilt, 1.0);
    for _ in 0..3 {
        sim.render_ptz(pose, pose, &mut img);
        let t = sim.truth();
        let o = t.objects.iter().find(|o| o.id == id)?;
        let b = o.ptz_bbox?;
        let (w, h) = (img.width as f64, img.height as f64);
        let fill = (b.w / w).max(b.h / h);
        let zoom = (pose.zoom * 0.8 / fill).clamp(sim.ptz_rig().zoom_min, sim.ptz_rig().zoom_max);
        if (zoom / pose.zoom - 1.0).abs() < 0.03 {
            let inside = b.x > 2.0 && b.y > 2.0 && b.right() < w - 2.0 && b.bottom() < h - 2.0;
            return (inside && o.ptz_visible_fraction > 0.9).then_some((img, pose.zoom));
        }
        // Re-aim at the centre of what is visible, then zoom.
        let c = b.center();
        let ray = sim.ptz_rig().camera(pose).unproject(c);
        let (pan, tilt) = sim.ptz_rig().aim(&(sim.ptz_rig().position + ray));
        pose = PtzPose::new(pan, tilt, zoom);
    }
    sim.render_ptz(pose, pose, &mut img);
    let t = sim.truth();
    let o = t.objects.iter().find(|o| o.id == id)?;
    (o.ptz_visible_fraction > 0.9).then_some((img, pose.zoom))
}

/// Box-filter downscale to `w` x `h`.
fn downscale(src: &BgrImage, w: usize, h: usize) -> BgrImage {
    let mut out = BgrImage::new(w, h);
    let (sx, sy) = (src.width as f64 / w as f64, src.height as f64 / h as f64);
    for y in 0..h {
        let (y0, y1) = ((y as f64 * sy) as usize, (((y + 1) as f64 * sy).ceil() as usize).min(src.height));
        for x in 0..w {
            let (x0, x1) = ((x as f64 * sx) as usize, (((x + 1) as f64 * sx).ceil() as usize).min(src.width));
            let mut acc = [0u32; 3];
            for yy in y0..y1 {
                for xx in x0..x1 {
                    let p = src.get(xx, yy);
                    for c in 0..3 {
                        acc[c] += p[c] as u32;
                    }
                }
            }
            let n = ((y1 - y0) * (x1 - x0)).max(1) as u32;
            out.set(x, y, acc.map(|a| ((a + n / 2) / n) as u8));
        }
    }
    out
}

fn blit(dst: &mut BgrImage, src: &BgrImage, x0: usize, y0: usize) {
    for y in 0..src.height.min(dst.height.saturating_sub(y0)) {
        let n = src.width.min(dst.width.saturating_sub(x0));
        let d = 3 * ((y0 + y) * dst.width + x0);
        dst.data[d..d + 3 * n].copy_from_slice(&src.data[3 * y * src.width..3 * (y * src.width + n)]);
    }
}

fn class_colour(c: ObjectClass) -> [u8; 3] {
    match c {
        ObjectClass::Van => [255, 80, 0],
        ObjectClass::Car => [0, 220, 0],
        ObjectClass::Motorcycle => [0, 140, 255],
        ObjectClass::Pedestrian => [230, 0, 230],
    }
}

/// Draws the outline of `r`, clipped to the image (for diagnostic pictures).
pub fn draw_rect(img: &mut BgrImage, r: crate::geom::Rect, colour: [u8; 3]) {
    if img.width == 0 || img.height == 0 {
        return;
    }
    let (x1, y1) = ((r.right().max(0.0) as usize).min(img.width - 1), (r.bottom().max(0.0) as usize).min(img.height - 1));
    let (x0, y0) = ((r.x.max(0.0) as usize).min(x1), (r.y.max(0.0) as usize).min(y1));
    for x in x0..=x1 {
        img.set(x, y0, colour);
        img.set(x, y1, colour);
    }
    for y in y0..=y1 {
        img.set(x0, y, colour);
        img.set(x1, y, colour);
    }
}

/// Writes a PNG contact sheet: the omni frame raw and with ground-truth boxes coloured by class,
/// and PTZ close-ups of a pedestrian, a motorcycle, a car and a van (aimed with
/// [`super::camera::PtzRig::aim`], zoomed to fill the view). Searches up to `max_search_s`
/// simulated seconds for a well-visible instance of each class.
pub fn contact_sheet(scenario: Scenario, path: &Path, max_search_s: f64) -> Result<(), SimError> {
    let mut sim = Simulator::new(scenario)?;
    let want = [ObjectClass::Pedestrian, ObjectClass::Motorcycle, ObjectClass::Car, ObjectClass::Van];
    let mut shots: Vec<Option<CloseUp>> = want.iter().map(|_| None).collect();
    let mut omni = BgrImage::new(0, 0);
    let mut last_omni = None;
    let frames = (max_search_s * sim.fps()) as u64;
    for _ in 0..frames {
        sim.render_omni(&mut omni);
        let truth = sim.truth();
        for (k, class) in want.iter().enumerate() {
            if shots[k].is_some() {
                continue;
            }
            let cand = truth.objects.iter().find(|o| {
                o.class == *class
                    && o.visible_fraction > 0.97
                    && o.omni_pixels > 60
                    && o.omni_theta_deg.is_some_and(|t| t.abs() < 45.0)
            });
            if let Some(o) = cand {
                if let Some((image, zoom)) = close_up(&mut sim, o.id) {
                    shots[k] = Some(CloseUp { class: *class, image, zoom });
                    let mut annotated = omni.clone();
                    for o in &truth.objects {
                        if let Some(b) = o.omni_bbox {
                            draw_rect(&mut annotated, b, class_colour(o.class));
                        }
                    }
                    last_omni = Some((omni.clone(), annotated));
                }
            }
        }
        if shots.iter().all(Option::is_some) {
            break;
        }
        for _ in 0..5 {
            sim.step();
        }
    }
    let shots: Vec<CloseUp> = shots
        .into_iter()
        .zip(want)
        .map(|(s, class)| s.ok_or(SimError::NoSubject { class, searched_s: max_search_s }))
        .collect::<Result<_, _>>()?;
    let Some((raw, annotated)) = last_omni else {
        return Err(SimError::NoSubject { class: want[0], searched_s: max_search_s });
    };
    let (ow, oh) = (raw.width, raw.height);
    let (tw, th) = (ow, ow * 3 / 4);
    let mut sheet = BgrImage::new(2 * ow, oh + 2 * th);
    blit(&mut sheet, &raw, 0, 0);
    blit(&mut sheet, &annotated, ow, 0);
    for (k, s) in shots.iter().enumerate() {
        let tile = downscale(&s.image, tw, th);
        blit(&mut sheet, &tile, (k % 2) * tw, oh + (k / 2) * th);
    }
    let mut labels = vec![
        ("omni (fisheye 528x480)".to_string(), 8, 22),
        ("truth: van blue, car green, moto orange, ped pink".to_string(), ow + 8, 22),
    ];
    for (k, s) in shots.iter().enumerate() {
        labels.push((format!("PTZ {:.1}x: {}", s.zoom, s.class), (k % 2) * tw + 8, oh + (k / 2) * th + 24));
    }
    write_with_labels(path, &sheet, &labels)
}

fn write_with_labels(path: &Path, img: &BgrImage, labels: &[(String, usize, usize)]) -> Result<(), SimError> {
    use opencv::core::{Point, Scalar};
    use opencv::imgproc;
    let cv = |e: opencv::Error| SimError::Video(video::VideoError::Write { path: path.to_path_buf(), reason: e.message });
    let mut mat = video::bgr_to_mat(img).map_err(cv)?;
    for (text, x, y) in labels {
        for (colour, thick) in [(Scalar::new(0.0, 0.0, 0.0, 0.0), 4), (Scalar::new(255.0, 255.0, 255.0, 0.0), 1)] {
            imgproc::put_text(
                &mut mat,
                text,
                Point::new(*x as i32, *y as i32),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.55,
                colour,
                thick,
                imgproc::LINE_AA,
                false,
            )
            .map_err(cv)?;
        }
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    }
    let name = path.to_string_lossy().into_owned();
    // Maximum PNG compression: the sheet is committed to the repository.
    let params = opencv::core::Vector::from_slice(&[opencv::imgcodecs::IMWRITE_PNG_COMPRESSION, 9]);
    if opencv::imgcodecs::imwrite(&name, &mat, &params).map_err(cv)? {
        Ok(())
    } else {
        Err(SimError::Video(video::VideoError::Write { path: path.to_path_buf(), reason: "OpenCV refused to write it".into() }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::interpolate_pose;

    #[test]
    fn ptz_path_parses_and_names_bad_lines() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("path.csv");
        std::fs::write(&p, "t_s,pan_deg,tilt_deg,zoom\n0,0,-19,1\n# turn\n2.5, -40, -10, 4\n").unwrap();
        let v = read_ptz_path(&p, (1.0, 24.0)).unwrap();
        assert_eq!(v.len(), 2);
        assert_eq!(v[1], PathEntry { t_s: 2.5, pose: PtzPose::new(-40.0, -10.0, 4.0) });
        std::fs::write(&p, "0,0,-19,1\n1,0,x,1\n").unwrap();
        let e = read_ptz_path(&p, (1.0, 24.0)).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("tilt_deg"), "{e}");
        std::fs::write(&p, "0,0,-19,30\n").unwrap();
        assert!(read_ptz_path(&p, (1.0, 24.0)).unwrap_err().to_string().contains("zoom"));
    }

    #[test]
    fn interpolation_endpoints() {
        let (a, b) = (PtzPose::new(10.0, -5.0, 2.0), PtzPose::new(30.0, 5.0, 8.0));
        assert_eq!(interpolate_pose(a, b, 0.0), a);
        assert!(interpolate_pose(a, b, 1.0).approx_eq(&b, 1e-9, 1e-9));
    }
}
