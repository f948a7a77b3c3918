//! Integration tests: sim_site — the simulated road site seen by both cameras.

use hybridcam::driver::PtzPose;
use hybridcam::geom::Point2;
use hybridcam::image::BgrImage;
use hybridcam::sim::scenario::Scenario;
use hybridcam::sim::{render_to_dir, RenderOptions, Simulator};
use nalgebra::Vector3;

fn scenario(seed: u64, sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match Scenario::load(&Scenario::default_path(), Some(seed), &sets) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

/// Noise, drift and shadows off: every pixel that differs from the background is an object.
const CLEAN: [&str; 3] = ["imaging.noise_sigma=0.0", "imaging.drift_amplitude=0.0", "imaging.shadows=false"];

#[test]
fn world_points_project_into_both_cameras_and_back() {
    let sim = Simulator::new(scenario(1, &[])).unwrap();
    let omni = sim.omni_camera();
    // Straight below the lens is the image centre.
    let foot = Vector3::new(omni.position.x, omni.position.y, 0.0);
    assert!(omni.project(&foot).unwrap().dist(sim.omni_center()) < 1e-9);
    let rig = sim.ptz_rig();
    let points = [
        Vector3::new(-12.0, -5.25, 0.0),
        Vector3::new(3.0, 1.75, 1.2),
        Vector3::new(9.0, 8.5, 1.7),
        Vector3::new(-30.0, -1.75, 0.7),
    ];
    for w in points {
        // Fisheye: world → pixel → ray → the point at the same distance → pixel.
        let px = omni.project(&w).unwrap();
        let ray = omni.unproject(px).unwrap();
        let dist = (w - omni.position).norm();
        let back = omni.position + ray * dist;
        assert!((back - w).norm() < 1e-6, "fisheye ray misses {w:?}");
        assert!(omni.project(&back).unwrap().dist(px) < 0.01);
        if w.z == 0.0 {
            assert!((omni.pixel_to_ground(px).unwrap() - w).norm() < 1e-6);
        }
        // Pinhole, aimed at the point and at an offset pose, at two zooms.
        let (pan, tilt) = rig.aim(&w);
        for (dp, zoom) in [(0.0, 1.0), (4.0, 1.0), (0.3, 12.0)] {
            let cam = rig.camera(PtzPose::new(pan + dp, tilt - dp / 2.0, zoom));
            let p = cam.project(&w).unwrap();
            if dp == 0.0 {
                assert!(p.dist(cam.center) < 1e-6, "aim missed: {p:?}");
            }
            let ray = cam.unproject(p);
            let back = cam.position + ray * (w - cam.position).norm();
            assert!(cam.project(&back).unwrap().dist(p) < 0.01);
            assert!((back - w).norm() < 1e-6);
        }
    }
}

#[test]
fn omni_boxes_enclose_exactly_the_rendered_object_pixels() {
    let mut sim = Simulator::new(scenario(3, &CLEAN)).unwrap();
    for _ in 0..10 {
        sim.step();
    }
    let mut img = BgrImage::new(0, 0);
    sim.render_omni(&mut img);
    let bg = sim.omni_background();
    let truth = sim.truth();
    let (w, h) = (img.width, img.height);
    let ids = sim.omni_ids();
    let boxes: Vec<_> = truth.objects.iter().filter_map(|o| o.omni_bbox.map(|b| (o, b))).collect();
    assert!(boxes.len() >= 8, "busy scene expected, {} objects visible", boxes.len());
    for (o, b) in &boxes {
        let mut n = 0;
        let mut differ = 0;
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for y in 0..h {
            for x in 0..w {
                if ids[y * w + x] == o.id {
                    n += 1;
                    (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                    differ += (img.get(x, y) != bg.get(x, y)) as u32;
                }
            }
        }
        assert_eq!(n, o.omni_pixels, "object {}", o.id);
        // The box encloses every id-buffer pixel and is tight to them.
        let tight = (x0 as f64, y0 as f64, (x1 + 1) as f64, (y1 + 1) as f64);
        assert_eq!(tight, (b.x, b.y, b.right(), b.bottom()), "object {} box {b:?}", o.id);
        // The object's pixels are really drawn (differ from the background).
        assert!(differ as f64 >= 0.8 * n as f64, "object {}: {differ} of {n} pixels differ", o.id);
        // Independent check against the geometry: the box lies inside the projected vertex bounds.
        let obj = sim.objects().iter().find(|p| p.id == o.id).unwrap();
        let pts: Vec<Point2> = obj.verts.iter().filter_map(|v| sim.omni_camera().project(v)).collect();
        let (mut gx0, mut gy0, mut gx1, mut gy1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in &pts {
            (gx0, gy0, gx1, gy1) = (gx0.min(p.x), gy0.min(p.y), gx1.max(p.x), gy1.max(p.y));
        }
        assert!(b.x >= gx0 - 2.0 && b.y >= gy0 - 2.0 && b.right() <= gx1 + 2.0 && b.bottom() <= gy1 + 2.0,
            "object {} box {b:?} outside its projected geometry {:?}", o.id, (gx0, gy0, gx1, gy1));
        assert!(o.visible_fraction > 0.0 && o.visible_fraction <= 1.0);
        assert!(o.omni_theta_deg.is_some());
    }
    // Nothing drawn lies outside every box by more than 1 px.
    for y in 0..h {
        for x in 0..w {
            if img.get(x, y) != bg.get(x, y) {
                let near = boxes.iter().any(|(_, b)| {
                    (x as f64) >= b.x - 1.0 && (x as f64) < b.right() + 1.0 && (y as f64) >= b.y - 1.0 && (y as f64) < b.bottom() + 1.0
                });
                assert!(near, "pixel ({x}, {y}) changed but is in no object box");
            }
        }
    }
}

#[test]
fn theta_is_zero_straight_across_the_road() {
    let sim = Simulator::new(scenario(1, &[])).unwrap();
    let omni = sim.omni_camera();
    // A point straight across the road from the mount lies on the road-normal direction.
    let p = omni.project(&Vector3::new(omni.position.x, -3.0, 0.0)).unwrap();
    let theta = hybridcam::geom::azimuth_deg(p, sim.omni_center(), sim.road_normal_deg());
    assert!(theta.abs() < 1e-6, "{theta}");
}

fn render_pair(seed: u64) -> (BgrImage, BgrImage) {
    let mut sim = Simulator::new(scenario(seed, &[])).unwrap();
    for _ in 0..3 {
        sim.step();
    }
    let (mut a, mut b) = (BgrImage::new(0, 0), BgrImage::new(0, 0));
    sim.render_omni(&mut a);
    let home = sim.ptz_home();
    sim.render_ptz(home, home, &mut b);
    (a, b)
}

#[test]
fn same_seed_renders_byte_identical_frames_and_other_seeds_differ() {
    let (o1, p1) = render_pair(11);
    let (o2, p2) = render_pair(11);
    assert!(o1.data == o2.data && p1.data == p2.data);
    let (o3, p3) = render_pair(12);
    assert!(o1.data != o3.data && p1.data != p3.data);
}

#[test]
fn moving_ptz_frames_blur_along_the_motion() {
    let mut sim = Simulator::new(scenario(2, &["imaging.noise_sigma=0.0"])).unwrap();
    // Horizontal over vertical gradient energy (squared, so smearing an edge into a ramp
    // lowers it): falls when detail is smeared sideways.
    let anisotropy = |img: &BgrImage| {
        let g = img.to_gray();
        let (mut h, mut v) = (0.0, 0.0);
        for y in 0..g.height - 1 {
            for x in 0..g.width - 1 {
                h += (g.get(x + 1, y) as f64 - g.get(x, y) as f64).powi(2);
                v += (g.get(x, y + 1) as f64 - g.get(x, y) as f64).powi(2);
            }
        }
        h / v
    };
    let mut img = BgrImage::new(0, 0);
    let mut render = |open: PtzPose, close: PtzPose| {
        sim.render_ptz(open, close, &mut img);
        anisotropy(&img)
    };
    let still = render(PtzPose::new(0.0, -19.0, 2.0), PtzPose::new(0.0, -19.0, 2.0));
    // 2.4° during the exposure (120 °/s for 20 ms), same mid pose.
    let pan = render(PtzPose::new(-1.2, -19.0, 2.0), PtzPose::new(1.2, -19.0, 2.0));
    let tilt = render(PtzPose::new(0.0, -20.2, 2.0), PtzPose::new(0.0, -17.8, 2.0));
    assert!(pan < 0.5 * still, "pan blur should smear sideways: {pan} vs still {still}");
    assert!(tilt > 2.0 * still, "tilt blur should smear vertically: {tilt} vs still {still}");
}

#[test]
fn scenario_errors_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, "seed = 3\n[traffic.car]\nrate_per_mni = 3.0\n").unwrap();
    let e = Scenario::load(&file, None, &[]).unwrap_err().to_string();
    assert!(e.contains("traffic.car.rate_per_mni") && e.contains("bad.toml"), "{e}");
    std::fs::write(&file, "fps = \"fast\"\n").unwrap();
    let e = Scenario::load(&file, None, &[]).unwrap_err().to_string();
    assert!(e.contains("`fps`"), "{e}");
    let default = Scenario::default_path();
    let e = Scenario::load(&default, None, &["road.lanes_per_direction=3".into()]).unwrap_err().to_string();
    assert!(e.contains("road.lanes_per_direction"), "{e}");
    let e = Scenario::load(&default, None, &["imaging.noise_sigmaa=1".into()]).unwrap_err().to_string();
    assert!(e.contains("imaging.noise_sigmaa"), "{e}");
    let e = Scenario::load(&default, None, &["ptz.dynamics.zoom_rate_per_s=0.5".into()]).unwrap_err().to_string();
    assert!(e.contains("ptz.dynamics.zoom_rate_per_s"), "{e}");
}

#[test]
fn render_to_dir_writes_deterministic_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("path.csv");
    std::fs::write(&path, "t_s,pan_deg,tilt_deg,zoom\n0.0,10,-15,2\n").unwrap();
    let run = |name: &str| {
        let opts = RenderOptions { seconds: 0.24, out_dir: dir.path().join(name), ptz_path: Some(path.clone()), progress: false };
        render_to_dir(scenario(4, &[]), &opts).unwrap()
    };
    let (a, b) = (run("a"), run("b"));
    assert_eq!(a.frames, 6);
    for (x, y) in [(&a.omni_video, &b.omni_video), (&a.ptz_video, &b.ptz_video), (&a.truth_jsonl, &b.truth_jsonl), (&a.omni_mot, &b.omni_mot)] {
        let (x, y) = (std::fs::read(x).unwrap(), std::fs::read(y).unwrap());
        assert!(!x.is_empty() && x == y);
    }
    let truth = std::fs::read_to_string(&a.truth_jsonl).unwrap();
    let frames: Vec<hybridcam::sim::truth::FrameTruth> = truth.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(frames.len(), 6);
    assert!(frames.iter().enumerate().all(|(k, f)| f.frame == k as u64));
    // The PTZ starts moving only after the command latency (0.15 s = frame 4).
    let pan = |f: &hybridcam::sim::truth::FrameTruth| f.ptz_pose.map(|p| p.pan_deg);
    assert_eq!(pan(&frames[0]), Some(0.0));
    assert!(pan(&frames[5]).unwrap() > 0.0);
    let mot = std::fs::read_to_string(&a.omni_mot).unwrap();
    let first: Vec<&str> = mot.lines().next().unwrap().split(',').collect();
    assert_eq!((first[0], first[6], first[9]), ("1", "1", "-1"));
    assert!(a.objects_seen > 5);
}
