//! CLEAR MOT (MOTA, MOTP, FP, FN, ID switches, fragmentations, MT/PT/ML) and ID metrics (IDF1,
//! IDP, IDR) on bounding boxes, plus MOT Challenge text I/O.
//!
//! # Matching (per frame, as py-motmetrics 1.4 and TrackEval do)
//! A gt box and a hypothesis box *may* correspond iff their IoU ≥ 0.5.
//! 1. **Don't care.** All gt boxes (regular and don't-care) are matched to the hypotheses by the
//!    gated Hungarian on `1 − IoU` (TrackEval's distractor pre-processing); a hypothesis matched to
//!    a don't-care box is removed from the frame. Don't-care boxes are never misses.
//! 2. **Continuity.** A regular gt whose most recent match was hypothesis `h` keeps `h` if `h` is
//!    present and the pair is IoU-valid (so a slightly better-overlapping stranger does not steal
//!    an established correspondence and fake two ID switches). As in py-motmetrics 1.4, "most
//!    recent" survives frames where the gt went unmatched; TrackEval only carries the previous
//!    frame's pairs, which can count an extra switch after a gap.
//! 3. **Hungarian** on the rest (most valid pairs first, then least total `1 − IoU`). A match whose
//!    hypothesis id differs from the one this gt was last matched to (in any earlier frame) is an
//!    **ID switch**.
//! 4. Unmatched regular gts are **misses** (FN). Unmatched hypotheses are **false positives**,
//!    except those overlapping a don't-care box by IoU ≥ 0.5, which are ignored.
//!
//! # Definitions
//! - MOTA = 1 − (FN + FP + IDSW) / max(1, gt_count); MOTP = mean IoU of the matches (TrackEval's
//!   form, higher is better; py-motmetrics reports 1 − this).
//! - Fragmentation: a gt trajectory goes from tracked to missed and is later tracked again
//!   (py-motmetrics' count of tracked→missed transitions between its first and last tracked frame).
//! - MT / PT / ML: gt ids tracked in ≥ 80 %, in [20 %, 80 %), in < 20 % of the frames they appear.
//! - ID metrics: every gt id is matched to at most one hypothesis id and vice versa so that the
//!   number of frames where the matched pair is IoU-valid (IDTP) is largest; IDFN = gt boxes − IDTP,
//!   IDFP = (non-ignored) hypothesis boxes − IDTP, IDF1 = 2·IDTP / (2·IDTP + IDFP + IDFN). The
//!   global matching is solved exactly per connected component of the "ever IoU-valid" graph,
//!   which keeps long sequences with thousands of ids cheap.
//! - Every ratio uses max(1, denominator), as TrackEval does, so empty inputs give finite numbers.
//!
//! Checked against py-motmetrics 1.4.0: every count and ratio agrees exactly on a golden sequence
//! (tests/golden/mot, test `tracking::mot_metrics_match_py_motmetrics_on_golden_sequence`) and on
//! three perturbed PETS09-S2L1 tracker outputs (not committed: derived from licensed gt).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::EvalError;
use crate::geom::Rect;
use crate::track::assign::{Assignment, Hungarian};

/// IoU at and above which a gt box and a hypothesis box may correspond.
pub const IOU_THRESHOLD: f64 = 0.5;

/// One box of one frame: a gt object or a hypothesis (track).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotBox {
    pub id: u64,
    pub rect: Rect,
    /// Ground truth only (ignored on hypotheses): a box nobody is asked to track (occluded,
    /// too small, a distractor). Hypotheses on it are neither hits nor false positives.
    pub dont_care: bool,
}

impl MotBox {
    /// A regular (scored) box.
    pub fn new(id: u64, rect: Rect) -> Self {
        Self { id, rect, dont_care: false }
    }
    /// A don't-care gt box.
    pub fn dont_care(id: u64, rect: Rect) -> Self {
        Self { id, rect, dont_care: true }
    }
}

/// One frame of ground truth and hypotheses.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MotFrame {
    pub frame: u64,
    pub gt: Vec<MotBox>,
    pub hyp: Vec<MotBox>,
}

impl MotFrame {
    /// Joins per-frame gt and hypothesis maps over the union of their frame numbers (in order).
    pub fn join(gt: &BTreeMap<u64, Vec<MotBox>>, hyp: &BTreeMap<u64, Vec<MotBox>>) -> Vec<MotFrame> {
        let frames: BTreeSet<u64> = gt.keys().chain(hyp.keys()).copied().collect();
        frames
            .into_iter()
            .map(|f| MotFrame {
                frame: f,
                gt: gt.get(&f).cloned().unwrap_or_default(),
                hyp: hyp.get(&f).cloned().unwrap_or_default(),
            })
            .collect()
    }
}

/// The CLEAR MOT and ID metrics of a sequence (see the module doc for the definitions).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MotSummary {
    pub mota: f64,
    /// Mean IoU of the matches (higher is better).
    pub motp: f64,
    pub idf1: f64,
    pub idp: f64,
    pub idr: f64,
    pub id_switches: u64,
    pub fp: u64,
    #[serde(rename = "fn")]
    pub fn_: u64,
    /// Matched gt boxes, switches included (TrackEval's CLEAR_TP; py-motmetrics' `num_matches`
    /// is this minus `id_switches`).
    pub matches: u64,
    /// Regular (not don't-care) gt boxes.
    pub gt_count: u64,
    /// Hypothesis boxes that were scored (not ignored for a don't-care box).
    pub hyp_count: u64,
    /// Hypothesis boxes ignored because they matched or covered a don't-care gt box.
    pub ignored: u64,
    pub fragmentations: u64,
    pub mostly_tracked: u64,
    pub partially_tracked: u64,
    pub mostly_lost: u64,
    /// Distinct gt ids with at least one regular box.
    pub gt_ids: u64,
    /// Distinct hypothesis ids with at least one scored box.
    pub hyp_ids: u64,
    pub idtp: u64,
    pub idfp: u64,
    pub idfn: u64,
    /// matches / gt_count.
    pub recall: f64,
    /// matches / hyp_count.
    pub precision: f64,
    pub frames: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct GtTrackStats {
    frames: u64,
    tracked: u64,
    ever_tracked: bool,
    /// Missed since its last tracked frame (a fragmentation if it is tracked again).
    in_gap: bool,
}

/// Accumulates frames and computes a [`MotSummary`]; frames must be added in time order.
#[derive(Debug, Clone, Default)]
pub struct MotAccumulator {
    frames: u64,
    matches: u64,
    fp: u64,
    fn_: u64,
    id_switches: u64,
    fragmentations: u64,
    ignored: u64,
    gt_count: u64,
    hyp_count: u64,
    sum_iou: f64,
    /// gt id → hypothesis id of its most recent match (continuity and ID switches).
    last: HashMap<u64, u64>,
    gt_stats: HashMap<u64, GtTrackStats>,
    hyp_frames: HashMap<u64, u64>,
    /// (gt id, hyp id) → frames where both were present and IoU-valid.
    pair_frames: HashMap<(u64, u64), u64>,
    last_matches: Vec<(u64, u64)>,
    // Work buffers reused between frames.
    solver: Hungarian,
    asg: Assignment,
    iou: Vec<f64>,
    costs: Vec<f64>,
    ids: Vec<u64>,
}

fn check_unique(boxes: &[MotBox], frame: u64, side: &'static str, ids: &mut Vec<u64>) -> Result<(), EvalError> {
    ids.clear();
    ids.extend(boxes.iter().map(|b| b.id));
    ids.sort_unstable();
    match ids.windows(2).find(|w| w[0] == w[1]) {
        Some(w) => Err(EvalError::DuplicateId { frame, side, id: w[0] }),
        None => Ok(()),
    }
}

impl MotAccumulator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the next frame. Errors (nothing is added) when an id repeats within `gt` or `hyp`;
    /// the error names the frame by its 1-based position in the sequence.
    pub fn add_frame(&mut self, gt: &[MotBox], hyp: &[MotBox]) -> Result<(), EvalError> {
        self.add_numbered_frame(self.frames + 1, gt, hyp)
    }

    /// [`MotAccumulator::add_frame`] for a [`MotFrame`] (errors name its frame number).
    pub fn add(&mut self, frame: &MotFrame) -> Result<(), EvalError> {
        self.add_numbered_frame(frame.frame, &frame.gt, &frame.hyp)
    }

    /// `(gt id, hypothesis id)` matches of the last frame added, sorted by gt id.
    pub fn last_matches(&self) -> &[(u64, u64)] {
        &self.last_matches
    }

    /// Frames added so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// [`MotAccumulator::add_frame`] with the caller's frame number (used only in errors).
    pub fn add_numbered_frame(&mut self, frame: u64, gt: &[MotBox], hyp: &[MotBox]) -> Result<(), EvalError> {
        check_unique(gt, frame, "ground-truth", &mut self.ids)?;
        check_unique(hyp, frame, "hypothesis", &mut self.ids)?;
        self.frames += 1;
        let (g_n, h_n) = (gt.len(), hyp.len());
        self.iou.clear();
        for g in gt {
            self.iou.extend(hyp.iter().map(|h| g.rect.iou(&h.rect)));
        }
        let valid = |iou: &[f64], g: usize, h: usize| iou[g * h_n + h] >= IOU_THRESHOLD;

        // 1. Hypotheses matched to don't-care boxes leave the frame.
        let mut hyp_live = vec![true; h_n];
        if gt.iter().any(|g| g.dont_care) {
            let all_g: Vec<usize> = (0..g_n).collect();
            let all_h: Vec<usize> = (0..h_n).collect();
            for (g, h) in self.match_iou(&all_g, &all_h, h_n) {
                if gt[g].dont_care {
                    hyp_live[h] = false;
                    self.ignored += 1;
                }
            }
        }

        // 2. Continuity with each gt's most recent match.
        let mut gt_match: Vec<Option<usize>> = vec![None; g_n];
        let mut hyp_taken = vec![false; h_n];
        for (g, gb) in gt.iter().enumerate() {
            if gb.dont_care {
                continue;
            }
            let Some(&prev_h) = self.last.get(&gb.id) else { continue };
            if let Some(h) = (0..h_n).find(|&h| hyp_live[h] && !hyp_taken[h] && hyp[h].id == prev_h) {
                if valid(&self.iou, g, h) {
                    gt_match[g] = Some(h);
                    hyp_taken[h] = true;
                }
            }
        }

        // 3. Hungarian on what is left.
        let rows: Vec<usize> = (0..g_n).filter(|&g| !gt[g].dont_care && gt_match[g].is_none()).collect();
        let cols: Vec<usize> = (0..h_n).filter(|&h| hyp_live[h] && !hyp_taken[h]).collect();
        if !rows.is_empty() && !cols.is_empty() {
            for (g, h) in self.match_iou(&rows, &cols, h_n) {
                if let Some(&last_h) = self.last.get(&gt[g].id) {
                    if last_h != hyp[h].id {
                        self.id_switches += 1;
                    }
                }
                gt_match[g] = Some(h);
                hyp_taken[h] = true;
            }
        }

        // 4. Book-keeping: matches, misses, false positives, ignored hypotheses.
        self.last_matches.clear();
        for (g, gb) in gt.iter().enumerate() {
            if gb.dont_care {
                continue;
            }
            self.gt_count += 1;
            let st = self.gt_stats.entry(gb.id).or_default();
            st.frames += 1;
            match gt_match[g] {
                Some(h) => {
                    self.matches += 1;
                    self.sum_iou += self.iou[g * h_n + h];
                    self.last.insert(gb.id, hyp[h].id);
                    self.last_matches.push((gb.id, hyp[h].id));
                    st.tracked += 1;
                    if st.in_gap {
                        self.fragmentations += 1;
                        st.in_gap = false;
                    }
                    st.ever_tracked = true;
                }
                None => {
                    self.fn_ += 1;
                    if st.ever_tracked {
                        st.in_gap = true;
                    }
                }
            }
        }
        self.last_matches.sort_unstable();
        for h in 0..h_n {
            if !hyp_live[h] {
                continue;
            }
            if !hyp_taken[h] {
                if (0..g_n).any(|g| gt[g].dont_care && valid(&self.iou, g, h)) {
                    hyp_live[h] = false;
                    self.ignored += 1;
                    continue;
                }
                self.fp += 1;
            }
            self.hyp_count += 1;
            *self.hyp_frames.entry(hyp[h].id).or_default() += 1;
        }

        // ID metrics count every IoU-valid co-occurrence, not only the CLEAR matches.
        for (g, gb) in gt.iter().enumerate() {
            if gb.dont_care {
                continue;
            }
            for h in 0..h_n {
                if hyp_live[h] && valid(&self.iou, g, h) {
                    *self.pair_frames.entry((gb.id, hyp[h].id)).or_default() += 1;
                }
            }
        }
        Ok(())
    }

    /// Gated Hungarian on `1 − IoU` between gt boxes `rows` and hypotheses `cols` of this frame's
    /// IoU matrix (`h_n` columns): most IoU-valid pairs first, then least total `1 − IoU`.
    /// Returns the pairs as (gt index, hypothesis index).
    fn match_iou(&mut self, rows: &[usize], cols: &[usize], h_n: usize) -> Vec<(usize, usize)> {
        self.costs.clear();
        for &g in rows {
            self.costs.extend(cols.iter().map(|&h| {
                let iou = self.iou[g * h_n + h];
                if iou >= IOU_THRESHOLD {
                    1.0 - iou
                } else {
                    f64::INFINITY
                }
            }));
        }
        // Admissible costs lie in [0, 0.5], so the solver's sentinel cannot overflow.
        if self.solver.solve(&self.costs, rows.len(), cols.len(), f64::INFINITY, &mut self.asg).is_err() {
            return Vec::new();
        }
        self.asg.pairs.iter().map(|&(r, c)| (rows[r], cols[c])).collect()
    }

    /// The summary of every frame added so far.
    pub fn summary(&self) -> MotSummary {
        let (idtp, gt_boxes, hyp_boxes) = self.id_true_positives();
        let idfn = gt_boxes - idtp;
        let idfp = hyp_boxes - idtp;
        let mut mt = 0;
        let mut pt = 0;
        let mut ml = 0;
        for st in self.gt_stats.values() {
            let r = st.tracked as f64 / st.frames.max(1) as f64;
            if r >= 0.8 {
                mt += 1;
            } else if r >= 0.2 {
                pt += 1;
            } else {
                ml += 1;
            }
        }
        let ratio = |a: f64, b: u64| a / b.max(1) as f64;
        MotSummary {
            mota: 1.0 - ratio((self.fn_ + self.fp + self.id_switches) as f64, self.gt_count),
            motp: ratio(self.sum_iou, self.matches),
            idf1: ratio(2.0 * idtp as f64, 2 * idtp + idfp + idfn),
            idp: ratio(idtp as f64, idtp + idfp),
            idr: ratio(idtp as f64, idtp + idfn),
            id_switches: self.id_switches,
            fp: self.fp,
            fn_: self.fn_,
            matches: self.matches,
            gt_count: self.gt_count,
            hyp_count: self.hyp_count,
            ignored: self.ignored,
            fragmentations: self.fragmentations,
            mostly_tracked: mt,
            partially_tracked: pt,
            mostly_lost: ml,
            gt_ids: self.gt_stats.len() as u64,
            hyp_ids: self.hyp_frames.len() as u64,
            idtp,
            idfp,
            idfn,
            recall: ratio(self.matches as f64, self.gt_count),
            precision: ratio(self.matches as f64, self.hyp_count),
            frames: self.frames,
        }
    }

    /// (IDTP, gt boxes, hypothesis boxes) of the optimal one-to-one gt-id ↔ hypothesis-id matching.
    fn id_true_positives(&self) -> (u64, u64, u64) {
        let gt_boxes: u64 = self.gt_stats.values().map(|s| s.frames).sum();
        let hyp_boxes: u64 = self.hyp_frames.values().sum();
        // Connected components of the bipartite "ever IoU-valid" graph (union–find over
        // gt ids 0..G and hypothesis ids G..G+H); each component is an independent assignment.
        let mut gt_index: HashMap<u64, usize> = HashMap::new();
        let mut hyp_index: HashMap<u64, usize> = HashMap::new();
        let mut edges: Vec<(usize, usize, u64)> = Vec::with_capacity(self.pair_frames.len());
        for (&(g, h), &n) in &self.pair_frames {
            let gl = gt_index.len();
            let gi = *gt_index.entry(g).or_insert(gl);
            let hl = hyp_index.len();
            let hi = *hyp_index.entry(h).or_insert(hl);
            edges.push((gi, hi, n));
        }
        let g_n = gt_index.len();
        let mut parent: Vec<usize> = (0..g_n + hyp_index.len()).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        for &(g, h, _) in &edges {
            let (a, b) = (find(&mut parent, g), find(&mut parent, g_n + h));
            if a != b {
                parent[a] = b;
            }
        }
        let mut comps: HashMap<usize, Vec<(usize, usize, u64)>> = HashMap::new();
        for &e in &edges {
            let root = find(&mut parent, e.0);
            comps.entry(root).or_default().push(e);
        }
        let mut solver = Hungarian::new();
        let mut asg = Assignment::default();
        let mut idtp = 0u64;
        for comp in comps.values() {
            if comp.len() == 1 {
                idtp += comp[0].2;
                continue;
            }
            let mut rows: Vec<usize> = comp.iter().map(|e| e.0).collect();
            rows.sort_unstable();
            rows.dedup();
            let mut cols: Vec<usize> = comp.iter().map(|e| e.1).collect();
            cols.sort_unstable();
            cols.dedup();
            let max = comp.iter().map(|e| e.2).max().unwrap_or(0) as f64;
            // Cost max − frames: every pair is admissible, so the solver matches min(rows, cols)
            // pairs and minimising the cost maximises the matched frames (weights are ≥ 0, so a
            // maximum-weight matching can always be completed with zero-weight pairs).
            let mut costs = vec![max; rows.len() * cols.len()];
            for &(g, h, n) in comp {
                let (r, c) = (rows.binary_search(&g).unwrap_or(0), cols.binary_search(&h).unwrap_or(0));
                costs[r * cols.len() + c] = max - n as f64;
            }
            if solver.solve(&costs, rows.len(), cols.len(), f64::INFINITY, &mut asg).is_err() {
                // Costs are frame counts (< 2^53), so the sentinel cannot overflow.
                continue;
            }
            idtp += asg.pairs.iter().map(|&(r, c)| (max - costs[r * cols.len() + c]) as u64).sum::<u64>();
        }
        (idtp, gt_boxes, hyp_boxes)
    }
}

/// How to read the columns of a MOT Challenge file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotRole {
    /// Ground truth. Column 7 is a "consider" flag: 0 marks a don't-care box (MOT15 uses it for
    /// people nobody is asked to track, e.g. PETS09-S2L1 ids 11 and 12). A row of exactly 9 columns
    /// is MOT16/17 gt (`…,conf,class,visibility`): only class 1 (pedestrian) is scored, every other
    /// class (distractors, static people, vehicles, reflections) becomes don't care — lenient to a
    /// tracker that also follows them, which a class-agnostic motion tracker does.
    GroundTruth,
    /// Tracker output: column 7 is a confidence and is ignored; every row is scored.
    Hypothesis,
}

fn parse_field<T: std::str::FromStr>(s: &str, what: &str) -> Result<T, String> {
    s.trim().parse::<T>().map_err(|_| format!("{what} {:?} is not a number", s.trim()))
}

/// An integer column that some writers print as a float ("3.0").
fn parse_index(s: &str, what: &str) -> Result<u64, String> {
    let t = s.trim();
    if let Ok(v) = t.parse::<u64>() {
        return Ok(v);
    }
    let v: f64 = parse_field(t, what)?;
    if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v < 9.0e15 {
        Ok(v as u64)
    } else {
        Err(format!("{what} {t:?} is not a non-negative integer"))
    }
}

/// Parses MOT Challenge text `frame,id,x,y,w,h[,conf[,…]]` (blank lines skipped); `path` only
/// names the source in errors. Boxes are grouped by frame, in file order within a frame.
pub fn parse_mot(text: &str, role: MotRole, path: &Path) -> Result<BTreeMap<u64, Vec<MotBox>>, EvalError> {
    let mut out: BTreeMap<u64, Vec<MotBox>> = BTreeMap::new();
    let mut seen: HashMap<(u64, u64), usize> = HashMap::new();
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let err = |problem: String| EvalError::Parse { path: path.to_path_buf(), line, problem };
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        let f: Vec<&str> = raw.split(',').collect();
        if f.len() < 6 {
            return Err(err(format!("expected at least 6 comma-separated columns (frame,id,x,y,w,h), found {}", f.len())));
        }
        let frame = parse_index(f[0], "frame").map_err(err)?;
        let id = parse_index(f[1], "id").map_err(err)?;
        let mut v = [0.0f64; 4];
        for (i, name) in ["x", "y", "width", "height"].iter().enumerate() {
            v[i] = parse_field::<f64>(f[2 + i], name).map_err(err)?;
            if !v[i].is_finite() {
                return Err(err(format!("{name} {:?} is not finite", f[2 + i].trim())));
            }
        }
        if v[2] < 0.0 || v[3] < 0.0 {
            return Err(err(format!("negative box size {}x{}", v[2], v[3])));
        }
        let conf = match f.get(6) {
            Some(s) => parse_field::<f64>(s, "conf").map_err(err)?,
            None => 1.0,
        };
        let dont_care = match role {
            MotRole::Hypothesis => false,
            MotRole::GroundTruth => {
                let class_ok = if f.len() == 9 { parse_index(f[7], "class").map_err(err)? == 1 } else { true };
                conf == 0.0 || !class_ok
            }
        };
        if let Some(first) = seen.insert((frame, id), line) {
            return Err(err(format!("id {id} appears twice in frame {frame} (first on line {first})")));
        }
        out.entry(frame).or_default().push(MotBox { id, rect: Rect::new(v[0], v[1], v[2], v[3]), dont_care });
    }
    Ok(out)
}

/// Reads a MOT Challenge text file (see [`parse_mot`] and [`MotRole`]).
pub fn read_mot_file(path: impl AsRef<Path>, role: MotRole) -> Result<BTreeMap<u64, Vec<MotBox>>, EvalError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| EvalError::Read { path: path.to_path_buf(), source })?;
    parse_mot(&text, role, path)
}

/// MOT Challenge text `frame,id,x,y,w,h,conf,-1,-1,-1`, one line per box, frames in order;
/// conf is 1, or 0 for don't-care boxes so that gt written here reads back the same.
/// Numbers are printed in Rust's shortest round-trip form.
pub fn format_mot(frames: &BTreeMap<u64, Vec<MotBox>>) -> String {
    let mut s = String::new();
    for (frame, boxes) in frames {
        for b in boxes {
            let conf = if b.dont_care { 0 } else { 1 };
            let r = b.rect;
            // Writing into a String cannot fail.
            let _ = writeln!(s, "{frame},{},{},{},{},{},{conf},-1,-1,-1", b.id, r.x, r.y, r.w, r.h);
        }
    }
    s
}

/// Writes [`format_mot`] to `path`.
pub fn write_mot_file(path: impl AsRef<Path>, frames: &BTreeMap<u64, Vec<MotBox>>) -> Result<(), EvalError> {
    let path = path.as_ref();
    std::fs::write(path, format_mot(frames)).map_err(|source| EvalError::Write { path: path.to_path_buf(), source })
}

/// Scores a tracker's MOT file against a gt MOT file (e.g. `hybridcam detect --mot-out` against
/// PETS09-S2L1 `gt.txt`, whose frame numbers both start at 1). Frames are the union of both files'
/// frame numbers, in order.
pub fn score_mot_files(gt_path: impl AsRef<Path>, hyp_path: impl AsRef<Path>) -> Result<MotSummary, EvalError> {
    let gt = read_mot_file(gt_path, MotRole::GroundTruth)?;
    let hyp = read_mot_file(hyp_path, MotRole::Hypothesis)?;
    let mut acc = MotAccumulator::new();
    for f in MotFrame::join(&gt, &hyp) {
        acc.add(&f)?;
    }
    Ok(acc.summary())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10x10 box at (x, y). Two such boxes shifted by d along one axis have IoU (10−d)/(10+d),
    /// which is ≥ 0.5 iff d ≤ 10/3.
    fn bx(id: u64, x: f64, y: f64) -> MotBox {
        MotBox::new(id, Rect::new(x, y, 10.0, 10.0))
    }

    fn run(frames: &[(Vec<MotBox>, Vec<MotBox>)]) -> MotSummary {
        let mut acc = MotAccumulator::new();
        for (g, h) in frames {
            acc.add_frame(g, h).unwrap();
        }
        acc.summary()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn perfect_tracking() {
        let frames: Vec<_> = (0..5)
            .map(|f| {
                let x = 10.0 * f as f64;
                (vec![bx(1, x, 0.0), bx(2, x, 50.0)], vec![bx(102, x, 50.0), bx(101, x, 0.0)])
            })
            .collect();
        let s = run(&frames);
        assert_eq!((s.mota, s.motp, s.idf1, s.idp, s.idr), (1.0, 1.0, 1.0, 1.0, 1.0));
        assert_eq!((s.matches, s.fp, s.fn_, s.id_switches, s.fragmentations), (10, 0, 0, 0, 0));
        assert_eq!((s.gt_ids, s.hyp_ids, s.mostly_tracked, s.frames), (2, 2, 2, 5));
    }

    #[test]
    fn one_swap_by_hand() {
        // gt 1 for 8 frames; hypothesis 7 covers frames 1-5, hypothesis 8 frames 6-8.
        // CLEAR: 8 matches, one switch at frame 6 → MOTA = 1 − 1/8.
        // ID: best pairing 1↔7 (5 frames): IDTP 5, IDFN 3, IDFP 3 (hyp 8) → IDF1 = 10/16.
        let frames: Vec<_> = (1..=8).map(|f| (vec![bx(1, 0.0, 0.0)], vec![bx(if f <= 5 { 7 } else { 8 }, 1.0, 0.0)])).collect();
        let s = run(&frames);
        assert_eq!(s.id_switches, 1);
        assert!(close(s.mota, 0.875));
        assert_eq!((s.idtp, s.idfn, s.idfp), (5, 3, 3));
        assert!(close(s.idf1, 0.625) && close(s.idp, 0.625) && close(s.idr, 0.625));
        assert!(close(s.motp, 9.0 / 11.0));
        assert_eq!(s.fragmentations, 0);
    }

    #[test]
    fn all_misses() {
        let frames: Vec<_> = (0..3).map(|_| (vec![bx(1, 0.0, 0.0), bx(2, 40.0, 0.0)], vec![])).collect();
        let s = run(&frames);
        assert_eq!((s.fn_, s.fp, s.matches, s.mostly_lost, s.idfn), (6, 0, 0, 2, 6));
        assert_eq!((s.mota, s.idf1, s.motp, s.recall), (0.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn false_positives_only_and_with_tracked_gt() {
        // No gt at all: 3 FPs, MOTA = 1 − 3/max(1, 0) = −2 (TrackEval's convention).
        let s = run(&[(vec![], vec![bx(1, 0.0, 0.0), bx(2, 50.0, 0.0)]), (vec![], vec![bx(1, 0.0, 0.0)])]);
        assert_eq!((s.fp, s.gt_count, s.hyp_count), (3, 0, 3));
        assert!(close(s.mota, -2.0));
        assert_eq!(s.idf1, 0.0);
        // One gt tracked in 4 frames plus a clutter hypothesis far away in 2 of them:
        // MOTA = 1 − 2/4; IDTP 4, IDFP 2, IDFN 0 → IDF1 = 8/10, IDP = 4/6, IDR = 1.
        let frames: Vec<_> = (0..4)
            .map(|f| {
                let mut h = vec![bx(5, 0.0, 0.0)];
                if f % 2 == 0 {
                    h.push(bx(9, 200.0, 200.0));
                }
                (vec![bx(1, 0.0, 0.0)], h)
            })
            .collect();
        let s = run(&frames);
        assert_eq!((s.fp, s.fn_, s.id_switches), (2, 0, 0));
        assert!(close(s.mota, 0.5));
        assert!(close(s.idf1, 0.8) && close(s.idp, 4.0 / 6.0) && close(s.idr, 1.0));
        assert!(close(s.precision, 4.0 / 6.0));
    }

    #[test]
    fn idf1_and_mota_disagree_by_hand() {
        // One gt for 10 frames.
        // Tracker X: hypothesis 1 in frames 1-5, hypothesis 2 in 6-10 → one switch:
        //   MOTA = 1 − 1/10 = 0.9; IDTP 5, IDFN 5, IDFP 5 → IDF1 = 0.5.
        // Tracker Y: hypothesis 1 in frames 1-7, nothing after → 3 misses:
        //   MOTA = 1 − 3/10 = 0.7; IDTP 7, IDFN 3, IDFP 0 → IDF1 = 14/17 ≈ 0.824.
        // MOTA prefers X, IDF1 prefers Y (it rewards keeping one identity).
        let x: Vec<_> = (1..=10).map(|f| (vec![bx(1, 0.0, 0.0)], vec![bx(if f <= 5 { 1 } else { 2 }, 0.0, 0.0)])).collect();
        let y: Vec<_> = (1..=10)
            .map(|f| (vec![bx(1, 0.0, 0.0)], if f <= 7 { vec![bx(1, 0.0, 0.0)] } else { vec![] }))
            .collect();
        let (sx, sy) = (run(&x), run(&y));
        assert!(close(sx.mota, 0.9) && close(sx.idf1, 0.5));
        assert!(close(sy.mota, 0.7) && close(sy.idf1, 14.0 / 17.0));
        assert!(sx.mota > sy.mota && sx.idf1 < sy.idf1);
    }

    #[test]
    fn previous_correspondences_are_kept_while_valid() {
        // Frame 1: gt A at x=0 ↔ hyp 1, gt B at x=4 ↔ hyp 2 (IoU(A,B) = 6/14 < 0.5, unambiguous).
        // Frame 2: hyp 1 at x=2 (IoU 2/3 with both), hyp 2 at x=1 (IoU 9/11 with A, 7/13 with B).
        // Hungarian alone would swap (cost 0.515 < 0.795) and count 2 switches; both old pairs
        // are still valid, so they are kept: no switch.
        let a = |x| bx(10, x, 0.0);
        let b = |x| bx(20, x, 0.0);
        let s = run(&[
            (vec![a(0.0), b(4.0)], vec![bx(1, 0.0, 0.0), bx(2, 4.0, 0.0)]),
            (vec![a(0.0), b(4.0)], vec![bx(1, 2.0, 0.0), bx(2, 1.0, 0.0)]),
        ]);
        assert_eq!((s.id_switches, s.matches, s.fp, s.fn_), (0, 4, 0, 0));
        // Once a pair becomes invalid the gt is re-matched, and that is a switch.
        let s = run(&[
            (vec![a(0.0)], vec![bx(1, 0.0, 0.0), bx(2, 30.0, 0.0)]),
            (vec![a(0.0)], vec![bx(1, 5.0, 0.0), bx(2, 1.0, 0.0)]),
        ]);
        assert_eq!((s.id_switches, s.fp), (1, 2));
        // The most recent match survives a gap: after a frame without hyp 1, hyp 1 is back
        // (IoU 2/3) next to a better-fitting hyp 2 (IoU 9/11); gt A keeps hyp 1.
        let s = run(&[
            (vec![a(0.0)], vec![bx(1, 0.0, 0.0)]),
            (vec![a(0.0)], vec![]),
            (vec![a(0.0)], vec![bx(1, 2.0, 0.0), bx(2, 1.0, 0.0)]),
        ]);
        assert_eq!((s.id_switches, s.matches, s.fp, s.fn_), (0, 2, 1, 1));
    }

    #[test]
    fn fragmentations_and_switch_across_a_gap() {
        // gt 1: missed (1), tracked by 7 (2-3), missed (4-5), tracked by 8 (6), missed (7).
        // One fragmentation (the 4-5 gap; misses before the first and after the last hit don't
        // count) and one switch 7 → 8: the last match survives the gap.
        let hyp_of = |f: u32| match f {
            2 | 3 => vec![bx(7, 0.0, 0.0)],
            6 => vec![bx(8, 0.0, 0.0)],
            _ => vec![],
        };
        let frames: Vec<_> = (1..=7).map(|f| (vec![bx(1, 0.0, 0.0)], hyp_of(f))).collect();
        let s = run(&frames);
        assert_eq!((s.fragmentations, s.id_switches, s.matches, s.fn_), (1, 1, 3, 4));
        assert_eq!((s.mostly_tracked, s.partially_tracked, s.mostly_lost), (0, 1, 0)); // 3/7
    }

    #[test]
    fn dont_care_rules() {
        let d = |x| MotBox::dont_care(50, Rect::new(x, 100.0, 10.0, 10.0));
        // Frame: gt 1 tracked by hyp 1; don't-care 50 with hyp 2 on it (ignored), hyp 3 also
        // covering it (IoU 9/11, unmatched: ignored too), hyp 4 half over it (IoU 1/3): an FP.
        let s = run(&[(
            vec![bx(1, 0.0, 0.0), d(0.0)],
            vec![bx(1, 0.0, 0.0), bx(2, 0.0, 100.0), bx(3, 1.0, 100.0), bx(4, 5.0, 100.0)],
        )]);
        assert_eq!((s.matches, s.fp, s.fn_, s.ignored), (1, 1, 0, 2));
        assert_eq!((s.gt_count, s.hyp_count, s.hyp_ids, s.gt_ids), (1, 2, 2, 1));
        assert!(close(s.mota, 0.0));
        assert_eq!((s.idtp, s.idfp, s.idfn), (1, 1, 0));
        // A don't-care box nobody covers is not a miss; an object occluded (don't care) in the
        // middle frame is neither missed there nor fragmented.
        let s = run(&[
            (vec![bx(1, 0.0, 0.0)], vec![bx(9, 0.0, 0.0)]),
            (vec![MotBox::dont_care(1, Rect::new(0.0, 0.0, 10.0, 10.0)), d(40.0)], vec![]),
            (vec![bx(1, 0.0, 0.0)], vec![bx(9, 0.0, 0.0)]),
        ]);
        assert_eq!((s.fn_, s.fp, s.matches, s.fragmentations, s.gt_count), (0, 0, 2, 0, 2));
        assert_eq!((s.mota, s.idf1), (1.0, 1.0));
    }

    #[test]
    fn duplicate_ids_are_errors_naming_the_frame() {
        let mut acc = MotAccumulator::new();
        acc.add_frame(&[bx(1, 0.0, 0.0)], &[]).unwrap();
        let e = acc.add_frame(&[], &[bx(3, 0.0, 0.0), bx(3, 9.0, 0.0)]).unwrap_err();
        assert_eq!(e.to_string(), "frame 2: hypothesis id 3 appears more than once");
        assert_eq!(acc.frames(), 1);
    }

    #[test]
    fn id_matching_is_global_not_greedy() {
        // gt 1 overlaps hyp 7 in 3 frames and hyp 8 in 4; gt 2 overlaps only hyp 8 (4 frames).
        // Greedy by count would take 1↔8 (4) and leave gt 2 with nothing: IDTP 4.
        // Optimal: 1↔7 (3) + 2↔8 (4) = 7.
        let mut frames = Vec::new();
        for _ in 0..3 {
            frames.push((vec![bx(1, 0.0, 0.0)], vec![bx(7, 0.0, 0.0)]));
        }
        for _ in 0..4 {
            frames.push((vec![bx(1, 0.0, 0.0), bx(2, 100.0, 0.0)], vec![bx(8, 0.0, 0.0)]));
        }
        for _ in 0..4 {
            frames.push((vec![bx(2, 100.0, 0.0)], vec![bx(8, 100.0, 0.0)]));
        }
        let s = run(&frames);
        assert_eq!(s.idtp, 7);
        assert_eq!((s.idfn, s.idfp), (15 - 7, 11 - 7));
    }

    const GT_TEXT: &str = "1,1,10,20,30,40,1,-1,-1,-1\n1,2,100,20,30,40,0,-1,-1,-1\n\n2,1,12.5,20,30,40,1,-1,-1,-1\n";

    #[test]
    fn parses_mot15_gt_and_hypotheses() {
        let gt = parse_mot(GT_TEXT, MotRole::GroundTruth, Path::new("gt.txt")).unwrap();
        assert_eq!(gt.len(), 2);
        assert_eq!(gt[&1], vec![MotBox::new(1, Rect::new(10.0, 20.0, 30.0, 40.0)), MotBox::dont_care(2, Rect::new(100.0, 20.0, 30.0, 40.0))]);
        assert_eq!(gt[&2][0].rect.x, 12.5);
        let hyp = parse_mot(GT_TEXT, MotRole::Hypothesis, Path::new("h.txt")).unwrap();
        assert!(!hyp[&1][1].dont_care);
        // Six columns are enough; integer columns may be written as floats.
        let h = parse_mot("3.0,4.0,1,2,3,4\n", MotRole::Hypothesis, Path::new("h.txt")).unwrap();
        assert_eq!(h[&3][0].id, 4);
    }

    #[test]
    fn mot17_gt_scores_pedestrians_only() {
        let t = "1,1,0,0,10,10,1,1,0.9\n1,2,50,0,10,10,1,7,1.0\n1,3,90,0,10,10,0,1,0.2\n";
        let gt = parse_mot(t, MotRole::GroundTruth, Path::new("gt.txt")).unwrap();
        let dc: Vec<bool> = gt[&1].iter().map(|b| b.dont_care).collect();
        assert_eq!(dc, vec![false, true, true]);
    }

    #[test]
    fn parse_errors_name_file_and_line() {
        let cases = [
            ("1,1,0,0,10,10\n1,2,0,0\n", 2, "at least 6"),
            ("\n1,1,zero,0,10,10\n", 2, "x \"zero\" is not a number"),
            ("1,1,0,0,-10,10\n", 1, "negative box size"),
            ("1,1,0,0,10,10\n1,1,5,0,10,10\n", 2, "id 1 appears twice in frame 1 (first on line 1)"),
            ("1,-1,0,0,10,10\n", 1, "id \"-1\" is not a non-negative integer"),
            ("1,1,0,0,inf,10\n", 1, "width \"inf\" is not finite"),
        ];
        for (text, line, what) in cases {
            let e = parse_mot(text, MotRole::Hypothesis, Path::new("dir/h.txt")).unwrap_err();
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("dir/h.txt:{line}: ")), "{msg}");
            assert!(msg.contains(what), "{msg}");
        }
        let e = read_mot_file("/nonexistent/gt.txt", MotRole::GroundTruth).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/gt.txt"), "{e}");
    }

    #[test]
    fn write_read_round_trip_and_self_score() {
        let dir = tempfile::tempdir().unwrap();
        let gt = parse_mot(GT_TEXT, MotRole::GroundTruth, Path::new("gt.txt")).unwrap();
        let p = dir.path().join("gt.txt");
        write_mot_file(&p, &gt).unwrap();
        assert_eq!(read_mot_file(&p, MotRole::GroundTruth).unwrap(), gt);
        assert!(std::fs::read_to_string(&p).unwrap().starts_with("1,1,10,20,30,40,1,-1,-1,-1\n1,2,100,20,30,40,0,"));
        let s = score_mot_files(&p, &p).unwrap();
        // The don't-care box read back as a hypothesis is ignored, not a false positive.
        assert_eq!((s.mota, s.idf1, s.matches, s.fp, s.ignored), (1.0, 1.0, 2, 0, 1));
    }
}
