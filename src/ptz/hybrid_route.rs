//! Which SVM the hybrid answer takes: the omni side's pick (DESIGN §3), with two guards for
//! an omni tally that is weak evidence for that pick.
//!
//! The choice is between two SVM groups (pedestrian/motorcycle, car/van), so the evidence for
//! it is the omni votes summed per group, not the single most-voted class: a track voted
//! car 8, van 7, motorcycle 8 left the region as a "motorcycle" (the tie went to the latest
//! vote) although 15 of its 23 votes say car/van (sparse seed 217, object 64, a van). And an
//! omni class decided on one or two frames (a fragment of a dark car entering the region as a
//! 9x8 px box) says little about the object; the PTZ's own H/W decider, voting on the same
//! object in side view, is the better judge then (sparse seed 202, object 49).
//!
//! Within the chosen group the paper lets the SVM alone decide. Here the omni side's votes for
//! the group's two classes weigh in too ([`HybridRouting::omni_weight`]): the answer is the
//! sign of `w·ln((o₁+1)/(o₂+1)) + ln((p₁+1)/(p₂+1))`, the omni and the SVM vote counts for the
//! two classes, a naive-Bayes sum of both cameras' evidence. Of the 25 wrong dense hybrid
//! answers before it, 17 had the omni class right and the SVM had outvoted it on PTZ views of
//! two merged vehicles, of the vehicle beside it, or of a car cut by a lamp post or seen
//! end-on, while the omni tally was clear (dense 227: 137, a van: omni van 44 to car 3, SVM car
//! 20 to van 10). A clear PTZ tally still overrules a hesitant omni one (README, "the omni votes
//! weigh in within the group"). Each side enters as a ratio of its counts, so the two cameras'
//! frame rates hardly matter (only through the +1 on short tallies).

use crate::class::ObjectClass;
use crate::classify::svm::PtzRoute;

/// The omni side's answer for a track: its decided class and the kNN votes behind it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OmniVerdict {
    pub class: ObjectClass,
    /// Votes per class, index [`ObjectClass::index`].
    pub votes: [u32; 4],
}

impl OmniVerdict {
    /// Total omni votes of one SVM group.
    fn group_votes(&self, route: PtzRoute) -> u32 {
        let (neg, pos) = route.classes();
        self.votes[neg.index()] + self.votes[pos.index()]
    }

    /// The class of `route`'s group the omni side prefers: its decided class when that is in
    /// the group, else the group's most-voted class (a tie to the first in index order).
    pub fn preferred_in(&self, route: PtzRoute) -> ObjectClass {
        if PtzRoute::for_class(self.class) == route {
            return self.class;
        }
        let group = ObjectClass::ALL.into_iter().filter(|c| PtzRoute::for_class(*c) == route);
        group.rev().max_by_key(|c| self.votes[c.index()]).unwrap_or(self.class)
    }
}

/// How the hybrid route is chosen from the omni verdict, and the class within it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HybridRouting {
    /// Route by the omni votes summed per SVM group (a tie: the decided class's group) instead
    /// of by the decided class alone.
    pub by_group_votes: bool,
    /// An omni verdict on fewer votes than this leaves the route to the PTZ's H/W decider
    /// (its majority over the object's PTZ frames); 0: never.
    pub min_omni_votes: u32,
    /// Weight of one omni vote against one PTZ (SVM) vote for the class within the group
    /// (module docs); 0: the SVM alone, as in the paper.
    pub omni_weight: f64,
}

impl Default for HybridRouting {
    fn default() -> Self {
        Self { by_group_votes: true, min_omni_votes: 3, omni_weight: 0.7 }
    }
}

impl HybridRouting {
    /// The paper's rule: the decided omni class alone picks the SVM, whose votes alone decide.
    pub const PLAIN: HybridRouting = HybridRouting { by_group_votes: false, min_omni_votes: 0, omni_weight: 0.0 };

    /// The class within `route`'s group from the omni verdict and the group's SVM votes
    /// (`svm`, index [`ObjectClass::index`]); `None` without an SVM vote. A tie (and, with
    /// `omni_weight` 0, an SVM tie) goes to the omni side's class in the group.
    pub fn class_in(&self, route: PtzRoute, omni: &OmniVerdict, svm: &[u32; 4]) -> Option<ObjectClass> {
        let (neg, pos) = route.classes();
        if svm[neg.index()] + svm[pos.index()] == 0 {
            return None;
        }
        // ln((pos + 1) / (neg + 1)) of a tally: > 0 for the SVM's positive class.
        let log_ratio = |v: &[u32; 4]| ((v[pos.index()] as f64 + 1.0) / (v[neg.index()] as f64 + 1.0)).ln();
        let score = self.omni_weight * log_ratio(&omni.votes) + log_ratio(svm);
        Some(if score > 1e-9 {
            pos
        } else if score < -1e-9 {
            neg
        } else {
            omni.preferred_in(route)
        })
    }

    /// The SVM group for an object with this omni verdict, given `decider` (the route the H/W
    /// decider picked most often over its PTZ frames, if it had any).
    pub fn route(&self, omni: &OmniVerdict, decider: Option<PtzRoute>) -> PtzRoute {
        let total: u32 = omni.votes.iter().sum();
        if let Some(d) = decider.filter(|_| total < self.min_omni_votes) {
            return d;
        }
        let by_class = PtzRoute::for_class(omni.class);
        if !self.by_group_votes {
            return by_class;
        }
        let (cv, pm) = (omni.group_votes(PtzRoute::CarVan), omni.group_votes(PtzRoute::PedestrianMotorcycle));
        match cv.cmp(&pm) {
            std::cmp::Ordering::Greater => PtzRoute::CarVan,
            std::cmp::Ordering::Less => PtzRoute::PedestrianMotorcycle,
            std::cmp::Ordering::Equal => by_class,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ObjectClass::*;
    use PtzRoute::*;

    fn verdict(class: ObjectClass, van: u32, car: u32, moto: u32, ped: u32) -> OmniVerdict {
        OmniVerdict { class, votes: [van, car, moto, ped] }
    }

    #[test]
    fn the_group_with_more_omni_votes_picks_the_svm() {
        let r = HybridRouting::default();
        // Seed 217's van: "motorcycle" on a tie, but 15 of 23 votes for car/van.
        let v = verdict(Motorcycle, 7, 8, 8, 0);
        assert_eq!(r.route(&v, Some(PedestrianMotorcycle)), CarVan);
        assert_eq!(HybridRouting::PLAIN.route(&v, Some(PedestrianMotorcycle)), PedestrianMotorcycle);
        assert_eq!(v.preferred_in(CarVan), Car, "the group's most-voted class breaks SVM ties");
        assert_eq!(v.preferred_in(PedestrianMotorcycle), Motorcycle);
        // A group tie stays with the decided class.
        assert_eq!(r.route(&verdict(Pedestrian, 0, 3, 0, 3), Some(CarVan)), PedestrianMotorcycle);
        assert_eq!(verdict(Van, 2, 2, 9, 9).preferred_in(PedestrianMotorcycle), Motorcycle, "a tie to the first in index order");
    }

    #[test]
    fn a_clear_omni_tally_outweighs_a_close_svm_one_and_not_a_clear_one() {
        let r = HybridRouting::default();
        let vans = verdict(Van, 44, 3, 0, 0);
        // Dense 227: 137, a van seen merged with a car in most PTZ frames: 10 van to 20 car.
        assert_eq!(r.class_in(CarVan, &vans, &[10, 20, 0, 0]), Some(Van));
        assert_eq!(HybridRouting::PLAIN.class_in(CarVan, &vans, &[10, 20, 0, 0]), Some(Car), "the paper: the SVM alone");
        // A clear SVM tally on a hesitant omni one: the SVM.
        assert_eq!(r.class_in(CarVan, &verdict(Van, 9, 7, 0, 0), &[1, 12, 0, 0]), Some(Car));
        assert_eq!(r.class_in(CarVan, &vans, &[0, 40, 0, 0]), Some(Car));
        // No SVM vote: no answer; an exact tie: the omni side's class in the group.
        assert_eq!(r.class_in(CarVan, &vans, &[0, 0, 5, 0]), None);
        assert_eq!(r.class_in(PedestrianMotorcycle, &verdict(Motorcycle, 0, 0, 4, 4), &[0, 0, 3, 3]), Some(Motorcycle));
    }

    #[test]
    fn a_verdict_on_too_few_votes_leaves_the_route_to_the_decider() {
        let r = HybridRouting::default();
        let one = verdict(Motorcycle, 0, 0, 1, 0);
        assert_eq!(r.route(&one, Some(CarVan)), CarVan);
        assert_eq!(r.route(&one, None), PedestrianMotorcycle, "no PTZ frame: the omni pick");
        assert_eq!(r.route(&verdict(Motorcycle, 0, 0, 3, 0), Some(CarVan)), PedestrianMotorcycle, "three votes are enough");
        assert_eq!(HybridRouting { min_omni_votes: 0, ..r }.route(&one, Some(CarVan)), PedestrianMotorcycle);
    }
}
