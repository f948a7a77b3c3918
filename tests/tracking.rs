//! Integration tests: tracking — the tracker on synthetic trajectories, scored with the CLEAR MOT /
//! ID metrics of `eval::mot`, and those metrics against py-motmetrics and real MOT ground truth.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use hybridcam::eval::{read_mot_file, score_mot_files, write_mot_file, MotAccumulator, MotBox, MotRole};
use hybridcam::geom::{Point2, Rect};
use hybridcam::track::{Detection, TrackState, Tracker, TrackerConfig, TrackerUpdate};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `../shared/data/real` seen from the project root (or from any ancestor, so git worktrees of the
/// project find it too); `HYBRIDCAM_REAL_DATA` overrides. `None` when absent.
fn real_data_dir() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("HYBRIDCAM_REAL_DATA") {
        return Some(PathBuf::from(p)).filter(|p| p.is_dir());
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .skip(1)
        .map(|a| a.join("shared/data/real"))
        .find(|p| p.is_dir())
}

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/mot").join(name)
}

#[test]
fn mot_metrics_match_py_motmetrics_on_golden_sequence() {
    // expected.json was written by py-motmetrics 1.4.0 (tests/golden/mot/make_goldens.py).
    let text = std::fs::read_to_string(golden("expected.json")).unwrap();
    let want: HashMap<String, f64> = serde_json::from_str(&text).unwrap();
    let s = score_mot_files(golden("gt.txt"), golden("hyp.txt")).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    assert!(close(s.mota, want["mota"]), "{} vs {}", s.mota, want["mota"]);
    // py-motmetrics reports MOTP as mean distance 1 − IoU; ours is mean IoU.
    assert!(close(s.motp, 1.0 - want["motp"]));
    assert!(close(s.idf1, want["idf1"]) && close(s.idp, want["idp"]) && close(s.idr, want["idr"]));
    assert_eq!(s.id_switches as f64, want["num_switches"]);
    assert_eq!(s.fp as f64, want["num_false_positives"]);
    assert_eq!(s.fn_ as f64, want["num_misses"]);
    // py-motmetrics' num_matches leaves out the matches that were switches.
    assert_eq!((s.matches - s.id_switches) as f64, want["num_matches"]);
    assert_eq!(s.fragmentations as f64, want["num_fragmentations"]);
    assert_eq!(s.mostly_tracked as f64, want["mostly_tracked"]);
    assert_eq!(s.partially_tracked as f64, want["partially_tracked"]);
    assert_eq!(s.mostly_lost as f64, want["mostly_lost"]);
    assert!(s.id_switches > 0 && s.fp > 0 && s.fragmentations > 0, "golden exercises every counter");
}

#[test]
fn pets09_gt_scored_against_itself() {
    let Some(real) = real_data_dir() else {
        eprintln!("skipping pets09_gt_scored_against_itself: ../shared/data/real is absent");
        return;
    };
    let gt_path = real.join("mot/PETS09-S2L1/gt.txt");
    let gt = read_mot_file(&gt_path, MotRole::GroundTruth).unwrap();
    // MOT15 gt: 200 frames; ids 11 and 12 are marked conf 0 (don't care) late in the clip.
    assert_eq!(gt.keys().next(), Some(&1));
    let dont_care: BTreeSet<u64> = gt.values().flatten().filter(|b| b.dont_care).map(|b| b.id).collect();
    assert_eq!(dont_care, BTreeSet::from([11, 12]));
    let s = score_mot_files(&gt_path, &gt_path).unwrap();
    assert_eq!((s.mota, s.idf1, s.motp), (1.0, 1.0, 1.0));
    assert_eq!((s.fp, s.fn_, s.id_switches), (0, 0, 0));
    assert!(s.ignored > 0, "hypotheses on don't-care boxes are ignored, not false positives");
    // The same gt written in our format and read back as a tracker output scores the same.
    let dir = tempfile::tempdir().unwrap();
    let hyp_path = dir.path().join("hyp.txt");
    write_mot_file(&hyp_path, &gt).unwrap();
    assert_eq!(score_mot_files(&gt_path, &hyp_path).unwrap(), s);
    // Dropping every 10th box of id 9 costs exactly those misses and makes fragmentations.
    let mut holey: BTreeMap<u64, Vec<MotBox>> = gt.clone();
    let mut dropped = 0;
    for (f, boxes) in holey.iter_mut() {
        if f % 10 == 5 {
            let n = boxes.len();
            boxes.retain(|b| b.id != 9);
            dropped += (n - boxes.len()) as u64;
        }
    }
    write_mot_file(&hyp_path, &holey).unwrap();
    let h = score_mot_files(&gt_path, &hyp_path).unwrap();
    assert!(dropped > 0);
    assert_eq!((h.fn_, h.fp, h.id_switches), (dropped, 0, 0));
    assert!(h.fragmentations > 0 && h.mota < 1.0);
}

/// Box of side `size` centred on `c`.
fn box_at(c: Point2, size: f64) -> Rect {
    Rect::new(c.x - size / 2.0, c.y - size / 2.0, size, size)
}

fn det(c: Point2, payload: usize) -> Detection {
    Detection { centroid: c, bbox: box_at(c, 16.0), area: 200, payload }
}

/// Confirmed (and coasting) tracks of an update as MOT hypotheses.
fn hypotheses(u: &TrackerUpdate) -> Vec<MotBox> {
    u.tracks.iter().filter(|t| t.state != TrackState::Tentative).map(|t| MotBox::new(t.id, t.bbox)).collect()
}

#[test]
fn crossing_targets_keep_their_ids() {
    // Two objects on an X: A from (100,100) moving (+4,+2) px/frame, B from (100,220) moving
    // (+4,−2); they meet at frame 30. Around the meeting the background model would merge them,
    // so frames 29-31 carry a single detection at their midpoint. Centroids jitter by 0.5 px.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
    let mut acc = MotAccumulator::new();
    let mut ids_of: HashMap<u64, BTreeSet<u64>> = HashMap::new();
    for f in 0..60 {
        let t = f as f64;
        let a = Point2::new(100.0 + 4.0 * t, 100.0 + 2.0 * t);
        let b = Point2::new(100.0 + 4.0 * t, 220.0 - 2.0 * t);
        let mut jitter = |p: Point2| Point2::new(p.x + rng.gen_range(-0.5..0.5), p.y + rng.gen_range(-0.5..0.5));
        let dets = if (29..=31).contains(&f) {
            vec![det(jitter(Point2::new(a.x, (a.y + b.y) / 2.0)), 0)]
        } else {
            vec![det(jitter(a), 0), det(jitter(b), 1)]
        };
        let u = tr.update(&dets);
        let gt = [MotBox::new(1, box_at(a, 16.0)), MotBox::new(2, box_at(b, 16.0))];
        acc.add_frame(&gt, &hypotheses(&u)).unwrap();
        for &(g, h) in acc.last_matches() {
            ids_of.entry(g).or_default().insert(h);
        }
    }
    let s = acc.summary();
    assert_eq!(s.id_switches, 0, "{s:?}");
    assert_eq!(ids_of[&1].len(), 1, "{ids_of:?}");
    assert_eq!(ids_of[&2].len(), 1, "{ids_of:?}");
    assert_ne!(ids_of[&1], ids_of[&2]);
    assert!(s.mota > 0.9, "{s:?}");
}

#[test]
fn ids_are_never_reused_and_tentatives_never_reported_confirmed() {
    // Targets come and go and clutter flickers; watch every id over 300 frames.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let cfg = TrackerConfig::default();
    let mut tr = Tracker::new(cfg).unwrap();
    let mut targets: Vec<(Point2, Point2, u32)> = Vec::new(); // position, velocity, frames left
    let mut ended: BTreeSet<u64> = BTreeSet::new();
    let mut max_id = 0u64;
    let mut hits: HashMap<u64, u32> = HashMap::new();
    let mut confirmed_ever: BTreeSet<u64> = BTreeSet::new();
    for _ in 0..300 {
        if targets.len() < 6 && rng.gen_bool(0.1) {
            let p = Point2::new(rng.gen_range(50.0..450.0), rng.gen_range(50.0..400.0));
            let v = Point2::new(rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0));
            targets.push((p, v, rng.gen_range(10..60)));
        }
        let mut dets: Vec<Detection> = Vec::new();
        for (p, v, left) in targets.iter_mut() {
            p.x += v.x;
            p.y += v.y;
            *left -= 1;
            if rng.gen_bool(0.9) {
                dets.push(det(*p, dets.len()));
            }
        }
        targets.retain(|t| t.2 > 0);
        for _ in 0..rng.gen_range(0..3) {
            dets.push(det(Point2::new(rng.gen_range(0.0..528.0), rng.gen_range(0.0..480.0)), dets.len()));
        }
        let u = tr.update(&dets);
        for t in &u.tracks {
            assert!(!ended.contains(&t.id), "id {} reappeared after it ended", t.id);
            if t.id > max_id {
                assert!(t.hits == 1 && t.age == 1, "a new id is a newborn track: {t:?}");
                max_id = t.id;
            }
            *hits.entry(t.id).or_default() = t.hits;
            if t.state == TrackState::Tentative {
                assert!(t.hits < cfg.confirm_hits, "{t:?}");
                assert!(!u.confirmed.contains(&t.id));
                assert!(!confirmed_ever.contains(&t.id), "a confirmed track went back to tentative");
            } else {
                assert!(t.hits >= cfg.confirm_hits, "{t:?}");
                confirmed_ever.insert(t.id);
            }
        }
        for id in u.confirmed.iter() {
            assert_eq!(hits[id], cfg.confirm_hits, "confirmed exactly at its {}th hit", cfg.confirm_hits);
        }
        for id in u.lost.iter().chain(&u.deleted) {
            assert!(ended.insert(*id), "id {id} ended twice");
            assert!(u.tracks.iter().all(|t| t.id != *id));
        }
        for id in &u.deleted {
            assert!(!confirmed_ever.contains(id), "deleted ids are tentatives");
        }
    }
    assert!(max_id > 20 && !ended.is_empty(), "the run exercised births and deaths ({max_id} ids)");
}

#[test]
fn short_clutter_stays_tentative_and_a_lost_track_is_not_resumed() {
    let cfg = TrackerConfig::default();
    let mut tr = Tracker::new(cfg).unwrap();
    let p = |f: u32| Point2::new(100.0 + 3.0 * f as f64, 200.0);
    // A flicker seen for confirm_hits − 1 frames is never confirmed and is deleted on its miss.
    for f in 0..cfg.confirm_hits - 1 {
        let u = tr.update(&[det(p(f), 0)]);
        assert!(u.confirmed.is_empty());
        assert!(hypotheses(&u).is_empty(), "tentative tracks are not reported as confirmed");
    }
    let u = tr.update(&[]);
    assert_eq!(u.deleted, vec![1]);
    // A real object: confirmed, then unseen; it coasts max_misses frames and is lost after.
    for f in 0..10 {
        tr.update(&[det(p(f), 0)]);
    }
    for k in 1..=cfg.max_misses {
        let u = tr.update(&[]);
        assert_eq!(u.tracks.len(), 1);
        assert_eq!((u.tracks[0].state, u.tracks[0].misses), (TrackState::Coasting, k));
    }
    let u = tr.update(&[]);
    assert_eq!(u.lost, vec![2]);
    // The object comes back where the lost track would be: a fresh id, born tentative.
    let u = tr.update(&[det(p(10 + cfg.max_misses + 1), 0)]);
    assert_eq!(u.tracks.len(), 1);
    assert_eq!((u.tracks[0].id, u.tracks[0].state), (3, TrackState::Tentative));
}
