//! The classification region |θ| ≤ half-width and the per-track class vote (DESIGN §2).
//!
//! Pure state, no channels: the omni loop feeds each track's θ (and, inside the region, that
//! frame's kNN class) to its [`TrackVote`] and turns the returned [`RegionTransition`]s into
//! events.
//!
//! Rules (chosen so a track jittering on the region border cannot flood events or change its
//! class):
//! - `Entered` is reported once, on the first frame the track is inside.
//! - `Left` is reported once, on the first frame it is outside after having been inside; that
//!   first exit decides the omni class. Later re-entries are tracked ([`TrackVote::inside`]) but
//!   add no votes and report nothing: an object is classified once.
//! - The decided class is the most-voted one; a tie goes to the tied class that was voted most
//!   recently (the latest view is the closest to the region's centre on the way out, or at least
//!   the freshest); no votes at all → `None` (UNKNOWN).
//! - A track lost while inside is decided by [`TrackVote::finish`].

use crate::class::ObjectClass;
use crate::geom::wrap_deg;

/// Where the omni classifier votes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionConfig {
    /// The region is |θ| ≤ this (degrees).
    pub half_width_deg: f64,
}

impl Default for RegionConfig {
    fn default() -> Self {
        Self { half_width_deg: 30.0 }
    }
}

impl RegionConfig {
    /// Whether angle θ (degrees, any range; wrapped first) is inside the region.
    pub fn contains(&self, theta_deg: f64) -> bool {
        wrap_deg(theta_deg).abs() <= self.half_width_deg
    }
}

/// A change a frame caused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegionTransition {
    /// First frame inside the region (starts a PTZ classify job).
    Entered,
    /// First exit (or loss inside): the omni class and the votes that chose it.
    Left { class: Option<ObjectClass>, votes: [u32; 4] },
}

/// One track's region state and votes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TrackVote {
    inside: bool,
    entered: bool,
    decided: Option<Option<ObjectClass>>,
    votes: [u32; 4],
    /// Frame counter of the latest vote per class (0 = never), for the tie rule.
    last_vote: [u64; 4],
    frames: u64,
}

impl TrackVote {
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds one frame: the track's θ and, if it was classified this frame, the kNN class
    /// (ignored outside the region and after the decision).
    pub fn update(
        &mut self,
        cfg: &RegionConfig,
        theta_deg: f64,
        class: Option<ObjectClass>,
    ) -> Option<RegionTransition> {
        self.frames += 1;
        let now_inside = cfg.contains(theta_deg);
        let was_inside = std::mem::replace(&mut self.inside, now_inside);
        if self.decided.is_some() {
            return None;
        }
        if now_inside {
            if let Some(c) = class {
                self.votes[c.index()] += 1;
                self.last_vote[c.index()] = self.frames;
            }
            if !self.entered {
                self.entered = true;
                return Some(RegionTransition::Entered);
            }
            None
        } else if was_inside {
            Some(self.decide())
        } else {
            None
        }
    }

    /// The track ended (lost or the run stopped): decides if it is inside and undecided.
    pub fn finish(&mut self) -> Option<RegionTransition> {
        (self.inside && self.decided.is_none()).then(|| self.decide())
    }

    fn decide(&mut self) -> RegionTransition {
        let best = self.votes.iter().copied().max().unwrap_or(0);
        let class = (best > 0)
            .then(|| {
                (0..4)
                    .filter(|&i| self.votes[i] == best)
                    .max_by_key(|&i| self.last_vote[i])
                    .and_then(ObjectClass::from_index)
            })
            .flatten();
        self.decided = Some(class);
        RegionTransition::Left { class, votes: self.votes }
    }

    /// Whether the last frame was inside the region.
    pub fn inside(&self) -> bool {
        self.inside
    }
    /// Votes so far (frozen after the decision).
    pub fn votes(&self) -> [u32; 4] {
        self.votes
    }
    /// The omni class once decided: `None` = not decided yet, `Some(None)` = decided UNKNOWN.
    pub fn decided(&self) -> Option<Option<ObjectClass>> {
        self.decided
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ObjectClass::*;

    #[test]
    fn region_boundary_and_wrapping() {
        let r = RegionConfig::default();
        assert!(r.contains(30.0) && r.contains(-30.0) && r.contains(0.0));
        assert!(!r.contains(30.001) && !r.contains(180.0));
        assert!(r.contains(350.0), "wrapped to -10");
    }

    #[test]
    fn enter_vote_leave() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        assert_eq!(t.update(&r, -50.0, Some(Van)), None, "outside votes are ignored");
        assert_eq!(t.update(&r, -29.0, Some(Car)), Some(RegionTransition::Entered));
        assert_eq!(t.update(&r, -10.0, Some(Car)), None);
        assert_eq!(t.update(&r, 0.0, Some(Van)), None);
        assert_eq!(t.update(&r, 10.0, None), None);
        assert_eq!(t.decided(), None);
        assert_eq!(
            t.update(&r, 31.0, Some(Van)),
            Some(RegionTransition::Left { class: Some(Car), votes: [1, 2, 0, 0] })
        );
        assert_eq!(t.decided(), Some(Some(Car)));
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
        let left = t.update(&r, 40.0, None);
        assert_eq!(left, Some(RegionTransition::Left { class: Some(Van), votes: [2, 2, 0, 0] }));
    }

    #[test]
    fn reentry_is_tracked_but_the_first_exit_decides() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        assert_eq!(t.update(&r, 25.0, Some(Pedestrian)), Some(RegionTransition::Entered));
        assert!(matches!(t.update(&r, 35.0, None), Some(RegionTransition::Left { class: Some(Pedestrian), .. })));
        assert_eq!(t.update(&r, 20.0, Some(Car)), None, "no second Entered");
        assert!(t.inside());
        assert_eq!(t.update(&r, 21.0, Some(Car)), None);
        assert_eq!(t.update(&r, 40.0, None), None, "no second Left");
        assert_eq!(t.votes(), [0, 0, 0, 1]);
        assert_eq!(t.decided(), Some(Some(Pedestrian)));
        assert_eq!(t.finish(), None);
    }

    #[test]
    fn no_votes_is_unknown_and_loss_inside_decides() {
        let r = RegionConfig::default();
        let mut t = TrackVote::new();
        t.update(&r, 0.0, None);
        assert_eq!(t.update(&r, 90.0, None), Some(RegionTransition::Left { class: None, votes: [0; 4] }));
        assert_eq!(t.decided(), Some(None));

        let mut lost = TrackVote::new();
        assert_eq!(lost.finish(), None, "never inside");
        lost.update(&r, 5.0, Some(Motorcycle));
        assert_eq!(
            lost.finish(),
            Some(RegionTransition::Left { class: Some(Motorcycle), votes: [0, 0, 1, 0] })
        );
        assert_eq!(lost.finish(), None);
    }

    #[test]
    fn born_inside_enters_on_its_first_frame() {
        let mut t = TrackVote::new();
        let r = RegionConfig { half_width_deg: 10.0 };
        assert_eq!(t.update(&r, 5.0, Some(Van)), Some(RegionTransition::Entered));
        assert_eq!(t.votes(), [1, 0, 0, 0]);
    }
}
