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

mod ptz_loop {
    use super::scenario;
    use hybridcam::classify::svm::PtzClassifier;
    use hybridcam::clock::SimClock;
    use hybridcam::driver::sim::{InjectedFault, SimPtzDriver};
    use hybridcam::driver::PtzDriver;
    use hybridcam::geom::Point2;
    use hybridcam::image::BgrImage;
    use hybridcam::mapping::lut::Lut;
    use hybridcam::omni::pipeline::{OmniEvent, OmniFrame, OmniTrack};
    use hybridcam::ptz::foreground::ForegroundParams;
    use hybridcam::ptz::pipeline::{PtzEvent, PtzLoopConfig, PtzPipeline};
    use hybridcam::ptz::scheduler::{JobKind, ScheduleEvent};
    use hybridcam::sim::Simulator;
    use hybridcam::track::tracker::TrackState;
    use std::collections::HashMap;
    use std::path::Path;

    /// Omni frames made from the simulator's truth (a perfect omni loop), so this test exercises
    /// the PTZ loop alone: tracks at the omni box centres, velocities from the previous frame.
    fn truth_omni(sim: &Simulator, frame: u64, prev: &mut HashMap<u64, Point2>, inside: &mut HashMap<u64, bool>) -> OmniFrame {
        let mut out = OmniFrame { frame, tracks: Vec::new(), events: Vec::new() };
        for o in sim.truth().objects {
            let (Some(b), Some(theta)) = (o.omni_bbox, o.omni_theta_deg) else { continue };
            if o.visible_fraction < 0.5 {
                continue;
            }
            let id = o.id as u64;
            let c = b.center();
            let v = prev.get(&id).map_or(Point2::new(0.0, 0.0), |p| Point2::new(c.x - p.x, c.y - p.y));
            prev.insert(id, c);
            let now_in = theta.abs() <= 30.0;
            if now_in && !inside.get(&id).copied().unwrap_or(false) {
                out.events.push(OmniEvent::EnteredRegion { track_id: id, frame, theta_deg: theta, bbox: b, centroid: c, velocity: v });
            }
            inside.insert(id, now_in);
            out.tracks.push(OmniTrack {
                id,
                state: TrackState::Confirmed,
                bbox: b,
                centroid: c,
                velocity: v,
                theta_deg: theta,
                in_region: now_in,
                frame_class: None,
                class: None,
                votes: [0; 4],
                exit_frames: None,
                blob: None,
            });
        }
        out
    }

    #[test]
    fn classify_jobs_aim_hold_classify_and_survive_driver_faults() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let lut = Lut::load(&root.join("lut/default.json")).unwrap();
        let models = PtzClassifier::load_dir(&root.join("training/models")).unwrap();
        let mut sim = Simulator::new(scenario(&["ptz.width=256", "ptz.height=192"])).unwrap();
        let clock = SimClock::new(sim.time_s());
        let mut driver = SimPtzDriver::builder(clock.clone())
            .dynamics(sim.scenario().ptz_dynamics())
            .home(sim.ptz_home())
            .fail_next_commands(2, InjectedFault::Rejected { reason: "locked by another user".into() })
            .build()
            .unwrap();
        let mech = driver.mechanics_handle();
        let cfg = PtzLoopConfig {
            foreground: ForegroundParams { min_area_px: 60.0, downscale: 2, ..Default::default() },
            home: sim.ptz_home(),
            // Every job aims (no holding the home view), so the injected faults are met, with
            // the lead's aim point: on this 10 s quarter-size scene the entry aim (which waits
            // for the object to walk into the view) classified no object in time; it is run by
            // the hybrid evaluation test below.
            classify_hold_zoom_ratio: None,
            classify_entry_margin_s: None,
            ..Default::default()
        };
        let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
        let (mut prev, mut inside) = (HashMap::new(), HashMap::new());
        let mut frame = BgrImage::new(0, 0);
        let (mut started, mut failed, mut classified_events, mut moving_classified) = (0, 0, 0, 0);
        for i in 0..250u64 {
            let mut omni_img = BgrImage::new(0, 0);
            sim.render_omni(&mut omni_img);
            let omni = truth_omni(&sim, i, &mut prev, &mut inside);
            clock.set(sim.time_s());
            let status = driver.status();
            let (open, close) = sim.exposure_poses(&mut mech.lock().unwrap());
            sim.render_ptz(open, close, &mut frame);
            let moving = status.as_ref().map(|s| s.moving).unwrap_or(true);
            let out = ptz.process(sim.time_s(), &omni, &frame, status, &mut driver as &mut dyn PtzDriver).unwrap();
            if moving && out.classified.is_some() {
                moving_classified += 1;
            }
            for e in &out.events {
                match e {
                    PtzEvent::Schedule(ScheduleEvent::Started { kind: JobKind::Classify, .. }) => started += 1,
                    PtzEvent::DriverFailed { error, .. } => {
                        assert!(error.contains("locked by another user"), "{error}");
                        failed += 1;
                    }
                    PtzEvent::PtzClassified { votes, ptz_only, .. } => {
                        assert!(votes.frames >= 1 && ptz_only.is_some(), "{votes:?}");
                        classified_events += 1;
                    }
                    _ => {}
                }
            }
            sim.step();
        }
        assert_eq!(failed, 2, "both injected faults reported");
        assert!(started >= 2, "classify jobs started: {started}");
        assert!(classified_events >= 1, "no object classified in 10 s");
        assert_eq!(moving_classified, 0, "a frame taken while moving was classified");
        let state = serde_json::to_value(ptz.state()).unwrap();
        assert!(state.get("job").is_some() && state["last_driver_error"].as_str().unwrap().contains("rejected"), "{state}");
        // The move-time model learned from real moves.
        assert!(ptz.delay_model().moves_seen() >= 1);
    }
}

mod hybrid {
    use super::scenario;
    use hybridcam::class::ObjectClass;
    use hybridcam::classify::knn::KnnModel;
    use hybridcam::classify::svm::{PtzClassifier, PtzRoute};
    use hybridcam::lockstep::hybrid_eval::{evaluate_hybrid_with, lead_by_name, HybridEvalParams};
    use hybridcam::lockstep::omni_eval::OmniEvalParams;
    use hybridcam::mapping::lut::Lut;
    use hybridcam::ptz::foreground::ForegroundParams;
    use hybridcam::ptz::pipeline::PtzEvent;
    use std::collections::BTreeMap;
    use std::path::Path;

    /// A short run on a quarter-size PTZ: omni, PTZ-only and hybrid are scored on the same
    /// objects, the hybrid route follows the omni class, the answers scored are those the loop
    /// published, and following yields frames.
    #[test]
    fn hybrid_eval_scores_the_same_objects_and_follows_pedestrians() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let knn = KnnModel::load(&root.join("training/models/knn.json")).unwrap();
        let lut = Lut::load(&root.join("lut/default.json")).unwrap();
        let models = PtzClassifier::load_dir(&root.join("training/models")).unwrap();
        let sc = scenario(&["ptz.width=256", "ptz.height=192", "traffic.pedestrian.rate_per_min=12"]);
        let params = HybridEvalParams {
            omni: OmniEvalParams { seconds: 24.0, ..Default::default() },
            target_class: Some(ObjectClass::Pedestrian),
            foreground: ForegroundParams { min_area_px: 60.0, downscale: 2, ..Default::default() },
            ..Default::default()
        };
        // What the loop published per track: the hybrid answer, and the tally with it.
        let mut published: BTreeMap<u64, (Option<ObjectClass>, u32)> = BTreeMap::new();
        let r = evaluate_hybrid_with(sc, &knn, None, &lut, &models, &params, |_, _| {}, |_, _, out, _| {
            for e in &out.events {
                match e {
                    PtzEvent::PtzClassified { track_id, hybrid: Some(h), votes, .. } => {
                        published.insert(*track_id, (Some(*h), votes.frames));
                    }
                    PtzEvent::HybridDecided { track_id, hybrid, votes, .. } => {
                        published.insert(*track_id, (*hybrid, votes.frames));
                    }
                    _ => {}
                }
            }
            Ok(())
        })
        .unwrap();
        let total = r.omni.classification.total;
        assert!(total >= 3, "{total} crossing objects");
        assert_eq!((r.ptz_only.classification.total, r.hybrid.classification.total), (total, total));
        // The paper's rule answers on the same objects (both SVMs vote on every frame).
        assert_eq!((r.hybrid_paper.classification.total, r.hybrid_paper.classification.classified), (total, r.hybrid.classification.classified));
        assert_eq!(r.per_object.len() as u64, total);
        assert!(r.ptz_only.classification.classified >= 1, "the PTZ classified nothing: {:?}", r.per_object);
        // The hybrid answer exists only with an omni class and a PTZ vote, and its route is the
        // omni class's: wrong_svm counts exactly the objects the omni loop misrouted.
        let misrouted = r
            .per_object
            .iter()
            .filter(|o| o.hybrid.is_some() && o.omni.map(PtzRoute::for_class) != Some(PtzRoute::for_class(o.class)))
            .count() as u64;
        assert_eq!(r.hybrid.wrong_svm, misrouted);
        // The scored answer is the published one, on the published tally: frames the PTZ
        // classifies after publication (a followed walker's) do not count.
        let mut checked = 0;
        for o in r.per_object.iter().filter(|o| o.ptz_frames > 0) {
            if let Some(&(hybrid, frames)) = o.track.and_then(|t| published.get(&t)) {
                assert_eq!(o.hybrid, hybrid, "{o:?}");
                assert_eq!(frames, o.ptz_frames, "{o:?}");
                checked += 1;
            }
        }
        assert!(checked >= 1, "no published answer: {published:?}");
        for o in &r.per_object {
            assert!(o.hybrid.is_none() || (o.omni.is_some() && o.ptz_frames > 0), "{o:?}");
            assert_eq!(o.ptz_only.is_some(), o.ptz_frames > 0, "{o:?}");
        }
        let f = r.follow.expect("follow figures with a target class");
        assert!(f.frames > 0 && f.targets >= 1, "{f:?}");
        assert!((0.0..=1.0).contains(&f.on_target_ratio) && (0.0..=1.0).contains(&f.mean_fill), "{f:?}");
        assert!(f.visible_frames + f.unmatched_frames <= f.frames, "{f:?}");
        assert!(lead_by_name("paper").is_ok() && lead_by_name("sideways").is_err());
    }
}

/// The classify zoom cap's height estimate ([`GroundTrack::height_deg`], from the omni box
/// through the LUT) against the object's true height in a 1x PTZ view pointed at it.
#[test]
fn the_omni_box_through_the_lut_estimates_the_ptz_view_height() {
    use hybridcam::driver::PtzPose;
    use hybridcam::mapping::lut::Lookup;
    use hybridcam::omni::pipeline::OmniTrack;
    use hybridcam::ptz::entry::GroundTrack;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lut = Lut::load(&root.join("lut/default.json")).unwrap();
    let mut sim = Simulator::new(scenario(&["ptz.width=512", "ptz.height=384"])).unwrap();
    let (w, h) = (512.0, 384.0);
    let f = (w / 2.0) / 27.5f64.to_radians().tan();
    let (mut omni, mut ptz) = (BgrImage::new(0, 0), BgrImage::new(0, 0));
    let mut ratios: Vec<(ObjectClass, f64)> = Vec::new();
    for frame in 0..750 {
        sim.step();
        if frame % 15 != 0 {
            continue;
        }
        sim.render_omni(&mut omni);
        let objects: Vec<_> = sim.truth().objects.into_iter().filter(|o| o.visible_fraction > 0.97 && o.omni_bbox.is_some_and(|b| b.area() > 60.0)).collect();
        for o in objects {
            let b = o.omni_bbox.unwrap();
            let Lookup::Reachable { pan_deg, tilt_deg, .. } = lut.lookup(b.center()) else { continue };
            let pose = PtzPose::new(pan_deg, tilt_deg, 1.0);
            sim.render_ptz(pose, pose, &mut ptz);
            let t = sim.truth();
            let Some(p) = t.objects.iter().find(|x| x.id == o.id).filter(|x| x.ptz_visible_fraction > 0.97).and_then(|x| x.ptz_bbox) else { continue };
            if p.y <= 1.0 || p.bottom() >= h - 1.0 {
                continue;
            }
            let truth_deg = ((p.bottom() - h / 2.0) / f).atan().to_degrees() - ((p.y - h / 2.0) / f).atan().to_degrees();
            let track = OmniTrack::at_box(1, b, hybridcam::geom::Point2::new(0.0, 0.0));
            let g = GroundTrack::of(&lut, &track, 25.0).unwrap();
            ratios.push((o.class, g.height_deg / truth_deg));
        }
    }
    // Pedestrians: about right. Cars: over (the box's tilt range spans the car's length on the
    // ground as well as its height), so the cap zooms them out more, never in too far.
    for (class, lo, hi) in [(ObjectClass::Pedestrian, 0.7, 1.3), (ObjectClass::Car, 1.1, 2.5)] {
        let mut r: Vec<f64> = ratios.iter().filter(|(c, _)| *c == class).map(|&(_, r)| r).collect();
        r.sort_by(f64::total_cmp);
        assert!(r.len() >= 5, "{class:?}: only {} samples", r.len());
        let median = r[r.len() / 2];
        println!("{class:?}: {} samples, estimate / truth: median {median:.2}, range {:.2}–{:.2}", r.len(), r[0], r[r.len() - 1]);
        assert!(median > lo && median < hi, "{class:?}: median {median}");
    }
}
