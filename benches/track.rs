//! Tracking benches, each with a baseline measured in the same run:
//! - `tracker/*`: `Tracker::update_into` (Kalman + gated Hungarian cascade) over 100 frames of
//!   10 or 40 moving targets plus clutter, against a greedy nearest-neighbour tracker (no filter,
//!   closest pairs first) on the same detections — the cheapest tracker worth the name.
//! - `assign/*`: the reusable Hungarian solver on random 10x10 and 50x50 costs against greedy
//!   assignment (cheapest pair first), and on 8x8 against brute force over all 8! permutations.
//!
//! Run: `cargo bench --bench track`; per-frame time = reported time / 100 for `tracker/*`.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use hybridcam::geom::{Point2, Rect};
use hybridcam::track::{Assignment, Detection, Hungarian, Tracker, TrackerConfig, TrackerUpdate};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

const W: f64 = 528.0;
const H: f64 = 480.0;
const WARM_FRAMES: usize = 20;
const BENCH_FRAMES: usize = 100;

/// Detections of `n` targets bouncing inside the omni frame (90 % detected, 1 px jitter) plus
/// about n/5 clutter blobs per frame.
fn scene(n: usize, frames: usize, seed: u64) -> Vec<Vec<Detection>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut targets: Vec<(Point2, Point2)> = (0..n)
        .map(|_| {
            let p = Point2::new(rng.gen_range(20.0..W - 20.0), rng.gen_range(20.0..H - 20.0));
            let v = Point2::new(rng.gen_range(-4.0..4.0), rng.gen_range(-4.0..4.0));
            (p, v)
        })
        .collect();
    let det = |c: Point2, k: usize| Detection { centroid: c, bbox: Rect::new(c.x - 8.0, c.y - 8.0, 16.0, 16.0), area: 200, payload: k };
    (0..frames)
        .map(|_| {
            let mut out = Vec::with_capacity(n + n / 5 + 1);
            for (p, v) in targets.iter_mut() {
                p.x += v.x;
                p.y += v.y;
                if p.x < 10.0 || p.x > W - 10.0 {
                    v.x = -v.x;
                }
                if p.y < 10.0 || p.y > H - 10.0 {
                    v.y = -v.y;
                }
                if rng.gen_bool(0.9) {
                    let c = Point2::new(p.x + rng.gen_range(-1.0..1.0), p.y + rng.gen_range(-1.0..1.0));
                    out.push(det(c, out.len()));
                }
            }
            for _ in 0..rng.gen_range(0..=2 * (n / 5)) {
                out.push(det(Point2::new(rng.gen_range(0.0..W), rng.gen_range(0.0..H)), out.len()));
            }
            out
        })
        .collect()
}

/// Baseline: tracks are last positions; each frame the closest (track, detection) pairs within
/// the gate are taken first; unmatched detections start tracks; tracks die after `max_misses`.
#[derive(Clone, Default)]
struct GreedyTracker {
    tracks: Vec<(u64, Point2, u32)>,
    next_id: u64,
    pairs: Vec<(f64, usize, usize)>,
    track_used: Vec<bool>,
    det_used: Vec<bool>,
}

impl GreedyTracker {
    fn update(&mut self, dets: &[Detection], gate: f64, max_misses: u32) {
        self.pairs.clear();
        for (i, t) in self.tracks.iter().enumerate() {
            for (j, d) in dets.iter().enumerate() {
                let dist = t.1.dist(d.centroid);
                if dist <= gate {
                    self.pairs.push((dist, i, j));
                }
            }
        }
        self.pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        self.track_used.clear();
        self.track_used.resize(self.tracks.len(), false);
        self.det_used.clear();
        self.det_used.resize(dets.len(), false);
        for &(_, i, j) in &self.pairs {
            if !self.track_used[i] && !self.det_used[j] {
                self.track_used[i] = true;
                self.det_used[j] = true;
                self.tracks[i].1 = dets[j].centroid;
                self.tracks[i].2 = 0;
            }
        }
        for (i, t) in self.tracks.iter_mut().enumerate() {
            if !self.track_used[i] {
                t.2 += 1;
            }
        }
        self.tracks.retain(|t| t.2 <= max_misses);
        for (j, d) in dets.iter().enumerate() {
            if !self.det_used[j] {
                self.next_id += 1;
                self.tracks.push((self.next_id, d.centroid, 0));
            }
        }
    }
}

fn bench_tracker(c: &mut Criterion) {
    let cfg = TrackerConfig::default();
    let mut g = c.benchmark_group("tracker");
    g.throughput(Throughput::Elements(BENCH_FRAMES as u64));
    for n in [10usize, 40] {
        let frames = scene(n, WARM_FRAMES + BENCH_FRAMES, 42 + n as u64);
        let (warm, timed) = frames.split_at(WARM_FRAMES);
        let mut tracker = Tracker::new(cfg).expect("default tracker config is valid");
        let mut greedy = GreedyTracker::default();
        for f in warm {
            tracker.update(f);
            greedy.update(f, cfg.gate_px, cfg.max_misses);
        }
        g.bench_with_input(BenchmarkId::new("kalman_hungarian", n), &timed, |b, timed| {
            let mut out = TrackerUpdate::default();
            b.iter_batched(
                || tracker.clone(),
                |mut t| {
                    for f in timed.iter() {
                        t.update_into(f, &mut out);
                    }
                    black_box(out.tracks.len())
                },
                BatchSize::SmallInput,
            )
        });
        g.bench_with_input(BenchmarkId::new("greedy_nn_baseline", n), &timed, |b, timed| {
            b.iter_batched(
                || greedy.clone(),
                |mut t| {
                    for f in timed.iter() {
                        t.update(f, cfg.gate_px, cfg.max_misses);
                    }
                    black_box(t.tracks.len())
                },
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

/// Greedy assignment: cheapest remaining pair first. Returns the total cost.
fn greedy_assign(costs: &[f64], n: usize, pairs: &mut Vec<(f64, usize, usize)>, used: &mut Vec<bool>) -> f64 {
    pairs.clear();
    pairs.extend(costs.iter().enumerate().map(|(k, &c)| (c, k / n, k % n)));
    pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    used.clear();
    used.resize(2 * n, false);
    let mut total = 0.0;
    for &(c, r, col) in pairs.iter() {
        if !used[r] && !used[n + col] {
            used[r] = true;
            used[n + col] = true;
            total += c;
        }
    }
    total
}

/// Exact baseline: minimum total cost over all permutations (Heap's algorithm).
fn brute_force(costs: &[f64], n: usize) -> f64 {
    let mut perm: Vec<usize> = (0..n).collect();
    let total = |p: &[usize]| p.iter().enumerate().map(|(r, &c)| costs[r * n + c]).sum::<f64>();
    let mut best = total(&perm);
    let mut cnt = vec![0usize; n];
    let mut i = 0;
    while i < n {
        if cnt[i] < i {
            if i % 2 == 0 {
                perm.swap(0, i);
            } else {
                perm.swap(cnt[i], i);
            }
            best = best.min(total(&perm));
            cnt[i] += 1;
            i = 0;
        } else {
            cnt[i] = 0;
            i += 1;
        }
    }
    best
}

fn random_costs(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..n * n).map(|_| rng.gen_range(0.0..100.0)).collect()
}

fn bench_assign(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut g = c.benchmark_group("assign");
    let mut solver = Hungarian::new();
    let mut out = Assignment::default();
    for n in [10usize, 50] {
        let m = random_costs(n, &mut rng);
        // How much worse greedy is, so the speed ratio can be read against it.
        let (mut pairs, mut used) = (Vec::new(), Vec::new());
        let (mut excess, trials) = (0.0, 50);
        for _ in 0..trials {
            let mm = random_costs(n, &mut rng);
            solver.solve(&mm, n, n, f64::INFINITY, &mut out).expect("finite costs");
            let opt = out.total_cost(&mm, n);
            excess += greedy_assign(&mm, n, &mut pairs, &mut used) / opt - 1.0;
        }
        eprintln!("assign {n}x{n}: greedy total cost exceeds the optimum by {:.1}% on average", 100.0 * excess / trials as f64);
        g.bench_with_input(BenchmarkId::new("hungarian", n), &m, |b, m| {
            b.iter(|| {
                solver.solve(black_box(m), n, n, f64::INFINITY, &mut out).expect("finite costs");
                black_box(out.pairs.len())
            })
        });
        g.bench_with_input(BenchmarkId::new("greedy_baseline", n), &m, |b, m| {
            b.iter(|| black_box(greedy_assign(black_box(m), n, &mut pairs, &mut used)))
        });
    }
    let n = 8;
    let m = random_costs(n, &mut rng);
    solver.solve(&m, n, n, f64::INFINITY, &mut out).expect("finite costs");
    assert!((out.total_cost(&m, n) - brute_force(&m, n)).abs() < 1e-9, "Hungarian is exact on 8x8");
    g.bench_with_input(BenchmarkId::new("hungarian", n), &m, |b, m| {
        b.iter(|| {
            solver.solve(black_box(m), n, n, f64::INFINITY, &mut out).expect("finite costs");
            black_box(out.pairs.len())
        })
    });
    g.bench_with_input(BenchmarkId::new("brute_force_baseline", n), &m, |b, m| b.iter(|| black_box(brute_force(black_box(m), n))));
    g.finish();
}

fn config() -> Criterion {
    // Short runs: the machine is shared; these timings are stable well within 2 s.
    Criterion::default().warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2)).sample_size(30)
}

criterion_group! { name = benches; config = config(); targets = bench_tracker, bench_assign }
criterion_main!(benches);
