//! Integration tests: ptz_side — calibration (LUT grid, zoom law), the PTZ loop, SVM data, the
//! hybrid evaluation. Small PTZ frames and coarse grids keep them fast.

use hybridcam::calib::grid::{calibrate_grid, check_lut, find_marker, GridCalibParams};
use hybridcam::calib::zoom::{collect_zoom_samples, fit_zoom, ZoomCalibParams};
use hybridcam::calib::SimPtzSession;
use hybridcam::class::ObjectClass;
use hybridcam::image::BgrImage;
use hybridcam::mapping::lut::{samples_from_csv, samples_to_csv, Lut};
use hybridcam::sim::scenario::Scenario;
use hybridcam::sim::Simulator;
use std::path::Path;

fn scenario(sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match Scenario::load(&Scenario::default_path(), Some(3), &sets) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

/// A quarter-size PTZ (same field of view) on a quiet road.
const SMALL_QUIET: [&str; 6] = [
    "ptz.width=256",
    "ptz.height=192",
    "traffic.car.rate_per_min=0",
    "traffic.van.rate_per_min=0",
    "traffic.motorcycle.rate_per_min=0",
    "traffic.pedestrian.rate_per_min=0",
];

#[test]
fn marker_detection_finds_a_magenta_disc_only() {
    let mut img = BgrImage::new(64, 48);
    for y in 0..48 {
        for x in 0..64 {
            img.set(x, y, [120, 200, 40]); // grass-ish
        }
    }
    assert!(find_marker(&img).is_none());
    for y in 10..14 {
        for x in 20..26 {
            img.set(x, y, [230, 10, 220]);
        }
    }
    let m = find_marker(&img).unwrap();
    assert!((m.centroid.x - 23.0).abs() < 1e-9 && (m.centroid.y - 12.0).abs() < 1e-9, "{m:?}");
    assert_eq!((m.pixels, m.width_px, m.height_px, m.touches_border), (24, 6.0, 4.0, false));
}

#[test]
fn grid_calibration_centres_markers_and_the_lut_points_within_a_degree() {
    let sim = Simulator::new(scenario(&SMALL_QUIET)).unwrap();
    let mut session = SimPtzSession::new(sim).unwrap();
    let params = GridCalibParams { step_px: 48.0, ..Default::default() };
    let mut calls = 0;
    let (spec, samples, report) = calibrate_grid(&mut session, &params, |_, _| calls += 1).unwrap();
    assert!(report.road_points >= 15, "{report:?}");
    // At 256x192 a few far markers stay too small to centre to 0.5 px (122 of 123 at 1024x768).
    assert!(report.valid as f64 >= 0.9 * (report.road_points + report.margin_points) as f64, "{report:?}");
    assert_eq!(calls, report.road_points + report.margin_points);
    // Round trip through the samples CSV, then the LUT.
    let (spec2, back) = samples_from_csv(Path::new("mem.csv"), &samples_to_csv(&spec, &samples)).unwrap();
    let lut = Lut::build(spec2, &back, "mem.csv").unwrap();
    let check = check_lut(&lut, &session.sim, 400, 1).unwrap();
    // A 48 px grid is coarse; the shipped 24 px one is checked by `lut check` (README figures).
    assert!(check.mean_error_deg < 1.5 && check.p95_error_deg < 6.0 && check.coverage > 0.9, "{check:?}");
    // A LUT with no valid point serves nothing.
    let empty = Lut::build(spec, &[], "none").unwrap();
    let c = check_lut(&empty, &session.sim, 50, 1).unwrap();
    assert_eq!((c.reachable, c.coverage), (0, 0.0));
}

#[test]
fn shipped_lut_loads_with_a_zoom_law() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("lut/default.json");
    let lut = Lut::load(&path).unwrap();
    let (valid, all) = lut.valid_points();
    assert!(valid > 80 && all == 483, "{valid}/{all}");
    let law = lut.zoom_law().expect("lut/default.json carries the fitted zoom law");
    assert!(law.zoom(50.0) > law.zoom(3000.0));
}

#[test]
fn zoom_calibration_fits_a_decreasing_law() {
    let mut sim = Simulator::new(scenario(&["ptz.width=256", "ptz.height=192"])).unwrap();
    let p = ZoomCalibParams { samples: 25, max_seconds: 60.0, class: ObjectClass::Car, ..Default::default() };
    let zs = collect_zoom_samples(&mut sim, &p, |_, _| {}).unwrap();
    assert!(zs.len() >= 10, "{}", zs.len());
    // Bigger in the omni image = nearer = less zoom (samples sorted by area, compare the ends).
    let mut sorted = zs.clone();
    sorted.sort_by(|a, b| a.area_px2.total_cmp(&b.area_px2));
    assert!(sorted[0].zoom > sorted[sorted.len() - 1].zoom, "{sorted:?}");
    let (law, rms) = fit_zoom(&zs, 24.0).unwrap();
    assert!(rms < 0.5 && law.max_zoom <= 24.0, "{law:?} {rms}");
    assert!(fit_zoom(&zs[..2], 24.0).is_err());
}
