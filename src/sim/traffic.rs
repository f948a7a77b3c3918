//! The seeded traffic generator: Poisson arrivals per class at both ends of the site, vehicles in
//! lanes (right-hand traffic: +x on the far side, −x on the near side) following the vehicle ahead
//! with the Intelligent Driver Model, pedestrians walking on both sidewalks in both directions.

use super::objects::{Posed, Shape};
use super::scenario::Scenario;
use super::world::World;
use crate::class::ObjectClass;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Comfortable acceleration and braking of the car-following model, m/s².
const ACCEL: f64 = 1.5;
const COMFORT_DECEL: f64 = 2.0;
/// Time step of the warm-up that fills the site before t = 0.
const WARMUP_DT: f64 = 0.1;

/// One road user.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    pub id: u32,
    pub shape: Shape,
    /// Ground position of the object centre.
    pub x: f64,
    pub y: f64,
    /// +1 moving towards +x, −1 towards −x.
    pub dir: f64,
    pub speed: f64,
    pub desired_speed: f64,
    /// Lane index (0 = next to the centre line) for vehicles; `None` for pedestrians.
    pub lane: Option<u32>,
    /// Gait phase (radians) of pedestrians.
    pub phase: f64,
}

impl Agent {
    pub fn class(&self) -> ObjectClass {
        self.shape.class
    }
    fn half_len(&self) -> f64 {
        self.shape.size_m[0] / 2.0
    }
    /// Heading in the maths sense (0 = +x, counter-clockwise from above).
    pub fn heading_rad(&self) -> f64 {
        if self.dir > 0.0 {
            0.0
        } else {
            std::f64::consts::PI
        }
    }
}

/// The traffic state.
#[derive(Debug, Clone)]
pub struct Traffic {
    rng: ChaCha8Rng,
    t: f64,
    next_arrival: [f64; 4],
    next_id: u32,
    pub agents: Vec<Agent>,
    rates: [f64; 4],
    speeds: [[f64; 2]; 4],
    direction_mix: f64,
    min_gap: f64,
    headway: f64,
    max_decel: f64,
    half_length: f64,
    lanes: u32,
    lane_width: f64,
    walks: [(f64, f64); 2],
}

impl Traffic {
    /// Traffic of a scenario, already run for a warm-up so the site is populated at t = 0.
    pub fn new(s: &Scenario, world: &World) -> Self {
        let tr = &s.traffic;
        let classes = [&tr.van, &tr.car, &tr.motorcycle, &tr.pedestrian];
        let mut t = Traffic {
            rng: ChaCha8Rng::seed_from_u64(s.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x7261_6666),
            t: 0.0,
            next_arrival: [0.0; 4],
            next_id: 1,
            agents: Vec::new(),
            rates: classes.map(|c| c.rate_per_min / 60.0),
            speeds: classes.map(|c| c.speed_m_s),
            direction_mix: tr.direction_mix,
            min_gap: tr.min_gap_m,
            headway: tr.time_headway_s,
            max_decel: tr.max_decel_m_s2,
            half_length: s.road.half_length_m,
            lanes: s.road.lanes_per_direction,
            lane_width: s.road.lane_width_m,
            walks: [world.sidewalk(true), world.sidewalk(false)],
        };
        // Long enough for the slowest walker to cross the site once.
        let slowest = t.speeds.iter().map(|s| s[0]).fold(f64::INFINITY, f64::min);
        let warmup = (2.0 * t.half_length / slowest).min(400.0);
        t.t = -warmup;
        for c in 0..4 {
            t.next_arrival[c] = t.t + t.exp_gap(c);
        }
        let steps = (warmup / WARMUP_DT).round() as usize;
        for _ in 0..steps {
            t.step(WARMUP_DT);
        }
        t.t = 0.0;
        t
    }

    fn exp_gap(&mut self, c: usize) -> f64 {
        if self.rates[c] <= 0.0 {
            return f64::INFINITY;
        }
        let u: f64 = self.rng.gen();
        -(1.0 - u).ln() / self.rates[c]
    }

    fn lane_y(&self, dir: f64, lane: u32) -> f64 {
        -dir * (lane as f64 + 0.5) * self.lane_width
    }

    /// Space (bumper to bumper) between the entry of a lane and the last vehicle that entered it.
    fn entry_gap(&self, dir: f64, lane: u32, half_len: f64) -> (f64, f64) {
        let entry = -dir * self.half_length;
        self.agents
            .iter()
            .filter(|a| a.lane == Some(lane) && a.dir == dir)
            .map(|a| (dir * (a.x - entry) - a.half_len() - half_len, a.speed))
            .fold((f64::INFINITY, f64::INFINITY), |best, g| if g.0 < best.0 { g } else { best })
    }

    fn spawn(&mut self, c: usize) {
        let class = ObjectClass::ALL[c];
        let dir = if self.rng.gen_bool(self.direction_mix) { 1.0 } else { -1.0 };
        let [lo, hi] = self.speeds[c];
        let desired = if hi > lo { self.rng.gen_range(lo..hi) } else { lo };
        let shape = Shape::random(class, &mut self.rng);
        let half_len = shape.size_m[0] / 2.0;
        let (y, lane, speed) = if class == ObjectClass::Pedestrian {
            let (y0, y1) = self.walks[self.rng.gen_range(0..2)];
            (self.rng.gen_range(y0 + 0.4..y1 - 0.4), None, desired)
        } else {
            let first = self.rng.gen_range(0..self.lanes);
            let mut chosen = None;
            for k in 0..self.lanes {
                let lane = (first + k) % self.lanes;
                let (gap, lead_speed) = self.entry_gap(dir, lane, half_len);
                let v = desired.min(lead_speed);
                if gap > self.min_gap + self.headway * v {
                    chosen = Some((lane, v));
                    break;
                }
            }
            // Both lanes blocked at the entry: the arrival is lost (a queue beyond the site).
            let Some((lane, v)) = chosen else { return };
            let wobble = if class == ObjectClass::Motorcycle { 0.7 } else { 0.2 };
            let y = self.lane_y(dir, lane) + self.rng.gen_range(-wobble..wobble);
            (y, Some(lane), v)
        };
        let phase = self.rng.gen_range(0.0..std::f64::consts::TAU);
        self.agents.push(Agent {
            id: self.next_id,
            shape,
            x: -dir * self.half_length,
            y,
            dir,
            speed,
            desired_speed: desired,
            lane,
            phase,
        });
        self.next_id += 1;
    }

    /// Advances everything by `dt` seconds.
    pub fn step(&mut self, dt: f64) {
        let t_end = self.t + dt;
        for c in 0..4 {
            while self.next_arrival[c] <= t_end {
                self.spawn(c);
                self.next_arrival[c] += self.exp_gap(c);
            }
        }
        self.follow(dt);
        for a in &mut self.agents {
            if a.lane.is_none() {
                a.x += a.dir * a.speed * dt;
                // One gait cycle (two steps) per ~0.8 body heights walked.
                a.phase += std::f64::consts::TAU * a.speed * dt / (0.8 * a.shape.size_m[2]);
            }
        }
        let end = self.half_length + 3.0;
        self.agents.retain(|a| a.dir * a.x <= end);
        self.t = t_end;
    }

    /// Intelligent Driver Model per lane, front vehicle first.
    fn follow(&mut self, dt: f64) {
        let mut order: Vec<usize> = (0..self.agents.len()).filter(|&i| self.agents[i].lane.is_some()).collect();
        order.sort_by(|&i, &j| {
            let (a, b) = (&self.agents[i], &self.agents[j]);
            (a.dir.total_cmp(&b.dir))
                .then(a.lane.cmp(&b.lane))
                .then((b.dir * b.x).total_cmp(&(a.dir * a.x)))
        });
        let root = (ACCEL * COMFORT_DECEL).sqrt();
        let mut leader: Option<usize> = None;
        for &i in &order {
            if let Some(l) = leader {
                let (la, me) = (&self.agents[l], &self.agents[i]);
                if la.dir != me.dir || la.lane != me.lane {
                    leader = None;
                }
            }
            let (v, v0) = (self.agents[i].speed, self.agents[i].desired_speed);
            let mut acc = ACCEL * (1.0 - (v / v0).powi(4));
            let mut lead_state = None;
            if let Some(l) = leader {
                let (la, me) = (&self.agents[l], &self.agents[i]);
                let gap = (me.dir * (la.x - me.x) - la.half_len() - me.half_len()).max(0.01);
                let s_star = self.min_gap + (v * self.headway + v * (v - la.speed) / (2.0 * root)).max(0.0);
                acc -= ACCEL * (s_star / gap).powi(2);
                lead_state = Some((la.x, la.half_len(), la.speed));
            }
            let acc = acc.max(-self.max_decel);
            let a = &mut self.agents[i];
            a.speed = (a.speed + acc * dt).max(0.0);
            a.x += a.dir * a.speed * dt;
            if let Some((lx, lh, ls)) = lead_state {
                // Never drive into the vehicle ahead, whatever the model says.
                let limit = lx - a.dir * (lh + a.half_len() + 0.5);
                if a.dir * (a.x - limit) > 0.0 {
                    a.x = limit;
                    a.speed = a.speed.min(ls);
                }
            }
            leader = Some(i);
        }
    }

    /// All agents posed for rendering.
    pub fn pose_all(&self, sun: &Vector3<f64>, ambient: f64, shadows: bool) -> Vec<Posed> {
        self.agents
            .iter()
            .map(|a| a.shape.pose(a.id, [a.x, a.y], a.heading_rad(), a.phase, sun, ambient, shadows))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warm_site_has_every_class_both_directions_and_no_collisions() {
        let s = Scenario::default();
        let w = World::new(&s);
        let mut t = Traffic::new(&s, &w);
        for _ in 0..250 {
            t.step(0.04);
        }
        let count = |c: ObjectClass| t.agents.iter().filter(|a| a.class() == c).count();
        for c in ObjectClass::ALL {
            assert!(count(c) > 0, "no {c} on the site");
        }
        assert!(t.agents.iter().any(|a| a.dir > 0.0) && t.agents.iter().any(|a| a.dir < 0.0));
        for a in &t.agents {
            for b in &t.agents {
                if a.id < b.id && a.lane.is_some() && a.lane == b.lane && a.dir == b.dir {
                    let gap = (a.x - b.x).abs() - a.half_len() - b.half_len();
                    assert!(gap > 0.0, "{} and {} overlap ({gap})", a.id, b.id);
                }
            }
            if a.lane.is_none() {
                let on_walk = t.walks.iter().any(|&(y0, y1)| a.y > y0 && a.y < y1);
                assert!(on_walk, "pedestrian {} off the sidewalk at y = {}", a.id, a.y);
            } else {
                // Right-hand traffic: +x on the far (−y) side.
                assert!(a.dir * a.y < 0.0);
            }
        }
    }

    #[test]
    fn same_seed_same_traffic() {
        let s = Scenario::default();
        let w = World::new(&s);
        let (a, b) = (Traffic::new(&s, &w), Traffic::new(&s, &w));
        assert_eq!(a.agents, b.agents);
        let s2 = Scenario { seed: 2, ..Scenario::default() };
        assert_ne!(a.agents, Traffic::new(&s2, &w).agents);
    }
}
