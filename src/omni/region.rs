//! The classification region |θ| ≤ half-angle and the per-track class vote (DESIGN §2).
//!
//! Pure state, no channels: the omni loop feeds each track's θ (and, inside the region, that
//! frame's kNN class) to its [`TrackVote`] and turns the returned [`RegionTransition`]s into
//! events ("entered region", "classified").
//!
//! Rules (chosen so a track jittering on the region border cannot flood events or change its
//! class):
//! - **Hysteresis**: a track outside enters when |θ| ≤ half-angle; a track inside leaves only
//!   when |θ| > half-angle + hysteresis (default 1°). A centroid wobbling by a pixel around
//!   θ = 30° therefore neither leaves nor re-enters. θ is wrapped into (−180°, 180°] first, so
//!   350° is −10° and the ±180° seam (the far side of the camera) is plain "outside".
//! - [`RegionTransition::EnteredRegion`] is reported once, on the first frame the track is inside.
//! - The first exit decides the omni class; later re-entries are tracked ([`TrackVote::inside`])
//!   but add no votes and report nothing: an object is classified once, and its PTZ job has
//!   already been started.
//! - The decided class is the most-voted one ([`VoteTally::winner`]); a tie goes to the tied
//!   class voted most recently (the freshest view, taken closest to where the object left).
//! - Leaving with no votes at all gives [`RegionTransition::Unclassified`] (class UNKNOWN).
//! - A track lost while inside is decided by [`TrackVote::finish`] on the votes it has, with
//!   [`DecisionCause::TrackLost`] so consumers can tell it from a clean exit.
//! - A non-finite θ (centroid exactly unusable) changes nothing and adds no vote.

use crate::class::ObjectClass;
use crate::geom::wrap_deg;

/// Where the omni classifier votes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionConfig {
    /// The region is |θ| ≤ this (degrees); DESIGN §2 default 30°.
    pub half_angle_deg: f64,
    /// An inside track leaves only beyond `half_angle_deg + hysteresis_deg` (degrees, ≥ 0).
    pub hysteresis_deg: f64,
}

impl Default for RegionConfig {
    fn default() -> Self {
        Self { half_angle_deg: 30.0, hysteresis_deg: 1.0 }
    }
}

impl RegionConfig {
    /// Whether θ (degrees, any range; wrapped first) is inside, given the track's previous
    /// state (`was_inside` selects the entry or the exit threshold).
    pub fn contains(&self, theta_deg: f64, was_inside: bool) -> bool {
        let limit = if was_inside { self.half_angle_deg + self.hysteresis_deg.max(0.0) } else { self.half_angle_deg };
        wrap_deg(theta_deg).abs() <= limit
    }

    /// Frames until a track inside, at θ now and `theta_next_deg` one frame on at its current
    /// velocity, crosses the exit threshold (`half_angle_deg + hysteresis_deg`), where its omni
    /// class is decided; `None` when it is not moving outwards. A linear extrapolation of θ:
    /// refined every frame, so it is exact as the exit nears.
    pub fn frames_to_exit(&self, theta_deg: f64, theta_next_deg: f64) -> Option<f64> {
        let (now, next) = (wrap_deg(theta_deg), wrap_deg(theta_next_deg));
        let outwards = (next.abs() - now.abs()).max(0.0);
        let limit = self.half_angle_deg + self.hysteresis_deg.max(0.0);
        (outwards > 1e-9 && now.abs() <= limit).then(|| (limit - now.abs()) / outwards)
    }
}

/// Why a track's omni class was decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecisionCause {
    /// The track left the region.
    LeftRegion,
    /// The track ended (lost, or the run stopped) while inside the region.
    TrackLost,
}

/// A change a frame caused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegionTransition {
    /// First frame inside the region (starts a PTZ classify job).
    EnteredRegion,
    /// The omni class, with the votes that chose it (indexed by [`ObjectClass::index`]).
    Classified { class: ObjectClass, votes: [u32; 4], cause: DecisionCause },
    /// Decided without a single vote (no blob was classified inside): the class stays UNKNOWN.
    Unclassified { cause: DecisionCause },
}

/// Per-class vote counts with the recency needed by the tie rule. Also used to vote over a
/// data set's per-object samples ([`crate::classify::dataset`]), so both decide alike.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VoteTally {
    votes: [u32; 4],
    /// Sequence number of the latest vote per class (0 = never).
    last: [u64; 4],
    seq: u64,
}

impl VoteTally {
    /// Adds one vote (the most recent so far).
    pub fn add(&mut self, class: ObjectClass) {
        self.seq += 1;
        self.votes[class.index()] += 1;
        self.last[class.index()] = self.seq;
    }
    /// Votes per class in table order.
    pub fn votes(&self) -> [u32; 4] {
        self.votes
    }
    /// Total votes.
    pub fn total(&self) -> u32 {
        self.votes.iter().sum()
    }
    /// Most-voted class; ties → the tied class voted most recently; `None` without votes.
    pub fn winner(&self) -> Option<ObjectClass> {
        let best = *self.votes.iter().max()?;
        if best == 0 {
            return None;
        }
        (0..4).filter(|&i| self.votes[i] == best).max_by_key(|&i| self.last[i]).and_then(ObjectClass::from_index)
    }
}

/// One track's region state and votes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TrackVote {
    inside: bool,
    entered: bool,
    decided: Option<Option<ObjectClass>>,
    tally: VoteTally,
}

impl TrackVote {
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds one frame: the track's θ and, if its blob was classified this frame, the kNN class
    /// (ignored outside the region and after the decision).
    pub fn update(&mut self, cfg: &RegionConfig, theta_deg: f64, class: Option<ObjectClass>) -> Option<RegionTransition> {
        if !theta_deg.is_finite() {
            return None;
        }
        let was_inside = self.inside;
        self.inside = cfg.contains(theta_deg, was_inside);
        if self.decided.is_some() {
            return None;
        }
        if self.inside {
            if let Some(c) = class {
                self.tally.add(c);
            }
            if !self.entered {
                self.entered = true;
                return Some(RegionTransition::EnteredRegion);
            }
            None
        } else if was_inside {
            Some(self.decide(DecisionCause::LeftRegion))
        } else {
            None
        }
    }

    /// The track ended (lost or the run stopped): decides on the votes so far if it is inside
    /// and undecided; `None` otherwise.
    pub fn finish(&mut self) -> Option<RegionTransition> {
        (self.inside && self.decided.is_none()).then(|| self.decide(DecisionCause::TrackLost))
    }

    fn decide(&mut self, cause: DecisionCause) -> RegionTransition {
        let class = self.tally.winner();
        self.decided = Some(class);
        match class {
            Some(class) => RegionTransition::Classified { class, votes: self.tally.votes(), cause },
            None => RegionTransition::Unclassified { cause },
        }
    }

    /// Whether the track is inside the region (after the last frame, with hysteresis).
    pub fn inside(&self) -> bool {
        self.inside
    }
    /// Whether it has ever been inside.
    pub fn entered(&self) -> bool {
        self.entered
    }
    /// Votes so far (frozen after the decision).
    pub fn votes(&self) -> [u32; 4] {
        self.tally.votes()
    }
    /// The class the votes would give now (for a live display before the decision).
    pub fn leading(&self) -> Option<ObjectClass> {
        self.tally.winner()
    }
    /// The omni class once decided: `None` = not decided yet, `Some(None)` = decided UNKNOWN.
    pub fn decided(&self) -> Option<Option<ObjectClass>> {
        self.decided
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use DecisionCause::*;
    use ObjectClass::*;
    use RegionTransition::*;

    #[test]
    fn frames_to_exit_counts_outward_motion_to_the_exit_threshold() {
        let r = RegionConfig::default();
        assert_eq!(r.frames_to_exit(21.0, 21.5), Some(20.0), "10° to 31° at 0.5° a frame");
        assert_eq!(r.frames_to_exit(-21.0, -22.0), Some(10.0), "either side");
        assert_eq!(r.frames_to_exit(21.0, 20.5), None, "moving inwards");
        assert_eq!(r.frames_to_exit(21.0, 21.0), None, "standing");
        assert_eq!(r.frames_to_exit(40.0, 41.0), None, "outside");
        assert_eq!(r.frames_to_exit(359.0, 358.0), Some(30.0), "wrapped: -1° to -2°");
    }

    #[test]
    fn region_boundary_hysteresis_and_wrapping() {
        let r = RegionConfig::default();
        assert!(r.contains(30.0, false) && r.contains(-30.0, false) && r.contains(0.0, false));
        assert!(!r.contains(30.5, false), "entry threshold is the half-angle");
        assert!(r.contains(30.5, true) && r.contains(-31.0, true), "exit threshold adds 1°");
        assert!(!r.contains(31.001, true));
        assert!(!r.contains(180.0, true) && !r.contains(-179.9, true));
        assert!(r.contains(350.0, false), "wrapped to -10");
        assert!(r.contains(-330.0, false), "wrapped to 30");
        let wide = RegionConfig { half_angle_deg: 179.5, hysteresis_deg: 1.0 };
        assert!(wide.contains(180.0, true) && wide.contains(-180.0, true) && !wide.contains(180.0, false));
    }

    #[test]
    fn enter_vote_leave() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        assert_eq!(t.update(&r, -50.0, Some(Van)), None, "outside votes are ignored");
        assert_eq!(t.update(&r, -29.0, Some(Car)), Some(EnteredRegion));
        assert_eq!(t.update(&r, -10.0, Some(Car)), None);
        assert_eq!(t.update(&r, 0.0, Some(Van)), None);
        assert_eq!(t.update(&r, 10.0, None), None);
        assert_eq!(t.leading(), Some(Car));
        assert_eq!(t.update(&r, 30.8, Some(Car)), None, "inside the hysteresis band: still inside, votes");
        assert_eq!(t.decided(), None);
        assert_eq!(t.update(&r, 31.5, Some(Van)), Some(Classified { class: Car, votes: [1, 3, 0, 0], cause: LeftRegion }));
        assert_eq!(t.decided(), Some(Some(Car)));
    }

    #[test]
    fn jitter_on_the_border_gives_one_entry_and_no_exit() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        let mut events = Vec::new();
        for i in 0..40 {
            let theta = 30.0 + if i % 2 == 0 { -0.4 } else { 0.4 }; // ±0.4° around the border
            events.extend(t.update(&r, theta, Some(Motorcycle)));
        }
        assert_eq!(events, [EnteredRegion]);
        assert_eq!(t.votes(), [0, 0, 40, 0], "every frame after entry was inside");
        // Without hysteresis the same jitter would exit on the second frame.
        let mut raw = TrackVote::new();
        let r0 = RegionConfig { hysteresis_deg: 0.0, ..r };
        raw.update(&r0, 29.6, Some(Car));
        assert!(matches!(raw.update(&r0, 30.4, None), Some(Classified { class: Car, .. })));
    }

    #[test]
    fn crossing_the_seam_at_180_is_outside() {
        // An object passing behind the camera (θ 170 → −170) never enters the ±30° region.
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        for theta in [170.0, 178.0, 180.0, -179.0, -171.0] {
            assert_eq!(t.update(&r, theta, Some(Car)), None);
        }
        assert!(!t.entered());
        // A region centred on the seam works through wrapping: θ − 180 is what the caller feeds.
        let mut seam = TrackVote::new();
        let events: Vec<_> =
            [170.0f64, 178.0, -179.0, -140.0].iter().filter_map(|th| seam.update(&r, th - 180.0, Some(Van))).collect();
        assert_eq!(events, [EnteredRegion, Classified { class: Van, votes: [3, 0, 0, 0], cause: LeftRegion }]);
    }

    #[test]
    fn tie_goes_to_the_most_recent_vote() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        t.update(&r, 0.0, Some(Van));
        t.update(&r, 1.0, Some(Car));
        t.update(&r, 2.0, Some(Car));
        t.update(&r, 3.0, Some(Van));
        t.update(&r, 4.0, None);
        assert_eq!(t.update(&r, 40.0, None), Some(Classified { class: Van, votes: [2, 2, 0, 0], cause: LeftRegion }));
        let mut tally = VoteTally::default();
        for c in [Pedestrian, Motorcycle, Motorcycle, Pedestrian, Car] {
            tally.add(c);
        }
        assert_eq!(tally.winner(), Some(Pedestrian), "pedestrian's last vote is later than motorcycle's");
        assert_eq!(tally.total(), 5);
        assert_eq!(VoteTally::default().winner(), None);
    }

    #[test]
    fn reentry_is_tracked_but_the_first_exit_decides() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        assert_eq!(t.update(&r, 25.0, Some(Pedestrian)), Some(EnteredRegion));
        assert!(matches!(t.update(&r, 35.0, None), Some(Classified { class: Pedestrian, .. })));
        assert_eq!(t.update(&r, 20.0, Some(Car)), None, "no second EnteredRegion");
        assert!(t.inside());
        assert_eq!(t.update(&r, 21.0, Some(Car)), None);
        assert_eq!(t.update(&r, 40.0, None), None, "no second decision");
        assert_eq!(t.votes(), [0, 0, 0, 1]);
        assert_eq!(t.decided(), Some(Some(Pedestrian)));
        assert_eq!(t.finish(), None);
    }

    #[test]
    fn no_votes_is_unclassified_and_loss_inside_decides_on_what_it_has() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        t.update(&r, 0.0, None);
        assert_eq!(t.update(&r, 90.0, None), Some(Unclassified { cause: LeftRegion }));
        assert_eq!(t.decided(), Some(None));

        let mut lost = TrackVote::new();
        assert_eq!(lost.finish(), None, "never inside");
        lost.update(&r, 5.0, Some(Motorcycle));
        assert_eq!(lost.finish(), Some(Classified { class: Motorcycle, votes: [0, 0, 1, 0], cause: TrackLost }));
        assert_eq!(lost.finish(), None, "decided once");

        let mut empty = TrackVote::new();
        empty.update(&r, 5.0, None);
        assert_eq!(empty.finish(), Some(Unclassified { cause: TrackLost }));

        let mut left = TrackVote::new();
        left.update(&r, 5.0, Some(Car));
        left.update(&r, 50.0, None);
        assert_eq!(left.finish(), None, "already outside and decided");
    }

    #[test]
    fn non_finite_theta_changes_nothing() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        t.update(&r, 10.0, Some(Car));
        assert_eq!(t.update(&r, f64::NAN, Some(Van)), None);
        assert!(t.inside());
        assert_eq!(t.votes(), [0, 1, 0, 0]);
    }

    #[test]
    fn born_inside_enters_on_its_first_frame() {
        let mut t = TrackVote::new();
        let r = RegionConfig { half_angle_deg: 10.0, hysteresis_deg: 0.0 };
        assert_eq!(t.update(&r, 5.0, Some(Van)), Some(EnteredRegion));
        assert_eq!(t.votes(), [1, 0, 0, 0]);
    }
}
