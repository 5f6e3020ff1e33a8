//! The two targets T1, T2: deterministic legs between waypoints, with seeded waypoint picks.
//!
//! A target moves along a straight **leg** from its origin toward its waypoint by `target_speed`
//! per decision step, waits `target_pause_steps` decision steps on arrival, and then picks the next
//! waypoint. Positions are a closed-form function of the leg and the step count
//! ([`Leg::position_at`]), so the motion a pick predicts is bit-for-bit the motion that happens.
//!
//! # What is guaranteed
//! With `(low, high]` the task's band ([`TaskConfig::target_band`]; DESIGN §3's is
//! `(2·r_comm, (N+1)·r_comm]`):
//!
//! 1. **At every decision step of every episode** (after placement and after every
//!    [`Targets::advance`]), the T1–T2 distance is in `(low, high]`. Targets only move between
//!    decision steps, so this is every instant the task ever sees.
//! 2. Every waypoint lies in `[0, 1)²`, so targets never leave the arena.
//! 3. A waypoint that was **sampled** ([`Pick::Sampled`]) lies outside every agent's radio range at
//!    the moment it is picked, and so does a sampled initial placement.
//!
//! Guarantee 1 is kept by an invariant: *each target's extended plan* (its current leg, then
//! standing at its waypoint forever) *keeps the distance in band at every future decision step*.
//! A pick accepts a candidate leg only if, against the other target's extended plan, the distance is
//! in band at every step until both have arrived (after which both stand still). Staying where it
//! is, the fallback, is the target's extended plan already, so the invariant survives it.
//!
//! Picks are bounded rejection sampling: [`MAX_SAMPLES`] uniform candidates in the arena. If none
//! passes, the target stays at its waypoint for another pause and tries again
//! ([`Pick::Fallback`], counted by [`Targets::fallbacks`]); guarantee 3 does not hold for a
//! fallback. A failed initial placement falls back to a fixed pair on the arena's horizontal
//! midline, at the middle of the band (also counted). With the defaults a placement practically
//! never falls back and about one pick in 2,000 does (a target in a corner, next to an agent, while
//! the other target is far into a long leg); the tests check thousands of episodes.
//!
//! Guarantee 1 is the default, [`BandKept::EveryStep`]. With [`BandKept::AtPicks`] a pick only
//! checks the band between the new waypoint and the other target's waypoint, so the targets may
//! pass within radio range of each other on the way (a control, not DESIGN's task).

use nalgebra::Vector2;
use rand::Rng;

use crate::config::{BandKept, TaskConfig};
use crate::radio::in_range;

/// Candidates drawn for one pick or placement before falling back.
pub const MAX_SAMPLES: usize = 1000;

/// How a waypoint (or the initial placement) was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    /// Sampled: outside every agent's radio range, distance band kept.
    Sampled,
    /// No sample passed: the target stays put for another pause (distance band still kept).
    Fallback,
}

/// A straight leg from `origin` to `waypoint` at a fixed speed per decision step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    origin: Vector2<f64>,
    waypoint: Vector2<f64>,
    /// Decision steps since the leg started.
    step: usize,
    /// First step at which the target is at the waypoint.
    arrival: usize,
}

impl Leg {
    fn new(origin: Vector2<f64>, waypoint: Vector2<f64>, speed: f64) -> Self {
        Self {
            origin,
            waypoint,
            step: 0,
            arrival: arrival_step((waypoint - origin).norm(), speed),
        }
    }

    /// The position `step` decision steps into the leg.
    pub fn position_at(&self, step: usize, speed: f64) -> Vector2<f64> {
        if step >= self.arrival {
            self.waypoint
        } else {
            // step < arrival implies the leg has positive length.
            let length = (self.waypoint - self.origin).norm();
            self.origin + (self.waypoint - self.origin) * (step as f64 * speed / length)
        }
    }
}

/// The smallest `k` with `k · speed ≥ length`.
fn arrival_step(length: f64, speed: f64) -> usize {
    let mut k = (length / speed).ceil() as usize;
    while (k as f64) * speed < length {
        k += 1;
    }
    while k > 0 && ((k - 1) as f64) * speed >= length {
        k -= 1;
    }
    k
}

/// T1 and T2.
#[derive(Debug, Clone)]
pub struct Targets {
    legs: [Leg; 2],
    speed: f64,
    pause_steps: usize,
    radio_range: f64,
    /// The arena's side, normalized: waypoints lie in `[0, side)²`.
    side: f64,
    band: (f64, f64),
    band_kept: BandKept,
    last_picks: [Option<Pick>; 2],
    fallbacks: usize,
}

impl Targets {
    /// Places both targets (in band, outside every agent's radio range) and picks their first
    /// waypoints. `agents` are the agents' positions, normalized.
    pub fn place<R: Rng + ?Sized>(
        config: &TaskConfig,
        agents: &[Vector2<f64>],
        rng: &mut R,
    ) -> Self {
        let mut targets = Self {
            legs: [Leg::new(Vector2::zeros(), Vector2::zeros(), config.target_speed); 2],
            speed: config.target_speed,
            pause_steps: config.target_pause_steps,
            radio_range: config.radio_range,
            side: config.arena_side,
            band: config.target_band(),
            band_kept: config.target_band_kept,
            last_picks: [None; 2],
            fallbacks: 0,
        };
        let placed = (0..MAX_SAMPLES).find_map(|_| {
            let p1 = uniform(rng, targets.side);
            let p2 = uniform(rng, targets.side);
            (targets.clear_of(agents, p1)
                && targets.clear_of(agents, p2)
                && targets.in_band(p1 - p2))
            .then_some([p1, p2])
        });
        let [p1, p2] = placed.unwrap_or_else(|| {
            targets.fallbacks += 1;
            let (low, high) = targets.band;
            let side = targets.side;
            let half = (low + high.min(side)) / 4.0;
            let c = side / 2.0;
            [Vector2::new(c - half, c), Vector2::new(c + half, c)]
        });
        targets.legs = [
            Leg::new(p1, p1, targets.speed),
            Leg::new(p2, p2, targets.speed),
        ];
        targets.last_picks = [
            Some(targets.pick(0, agents, rng)),
            Some(targets.pick(1, agents, rng)),
        ];
        targets
    }

    /// Moves both targets one decision step, then lets each target that has finished its pause
    /// pick its next waypoint (T1 first). `agents` are the agents' positions now, normalized.
    pub fn advance<R: Rng + ?Sized>(&mut self, agents: &[Vector2<f64>], rng: &mut R) {
        for leg in &mut self.legs {
            leg.step += 1;
        }
        for k in 0..2 {
            let leg = &self.legs[k];
            self.last_picks[k] =
                (leg.step >= leg.arrival + self.pause_steps).then(|| self.pick(k, agents, rng));
        }
    }

    /// Current positions `[T1, T2]`, normalized.
    pub fn positions(&self) -> [Vector2<f64>; 2] {
        self.legs.map(|leg| leg.position_at(leg.step, self.speed))
    }

    /// Current waypoints `[T1, T2]`, normalized.
    pub fn waypoints(&self) -> [Vector2<f64>; 2] {
        self.legs.map(|leg| leg.waypoint)
    }

    /// Current legs `[T1, T2]`.
    pub fn legs(&self) -> [Leg; 2] {
        self.legs
    }

    /// The picks made by the last placement or advance, per target (`None`: no pick).
    pub fn last_picks(&self) -> [Option<Pick>; 2] {
        self.last_picks
    }

    /// Placements and picks that fell back since placement.
    pub fn fallbacks(&self) -> usize {
        self.fallbacks
    }

    /// Whether a target-to-target offset is inside the band `(low, high]`.
    pub fn in_band(&self, offset: Vector2<f64>) -> bool {
        let d2 = offset.norm_squared();
        let (low, high) = self.band;
        d2 > low * low && d2 <= high * high
    }

    fn clear_of(&self, agents: &[Vector2<f64>], p: Vector2<f64>) -> bool {
        !agents.iter().any(|&a| in_range(a, p, self.radio_range))
    }

    /// Starts a new leg for target `k` from where it stands (see the module docs).
    fn pick<R: Rng + ?Sized>(&mut self, k: usize, agents: &[Vector2<f64>], rng: &mut R) -> Pick {
        let here = self.legs[k].waypoint;
        let other = self.legs[1 - k];
        for _ in 0..MAX_SAMPLES {
            let w = uniform(rng, self.side);
            if !self.clear_of(agents, w) {
                continue;
            }
            let leg = Leg::new(here, w, self.speed);
            if self.keeps_band(&leg, &other) {
                self.legs[k] = leg;
                return Pick::Sampled;
            }
        }
        self.legs[k] = Leg::new(here, here, self.speed);
        self.fallbacks += 1;
        Pick::Fallback
    }

    /// Whether a leg starting now keeps the band against `other`'s extended plan at every step
    /// until both have arrived ([`BandKept::EveryStep`]), or only at the two waypoints
    /// ([`BandKept::AtPicks`]).
    fn keeps_band(&self, leg: &Leg, other: &Leg) -> bool {
        if self.band_kept == BandKept::AtPicks {
            return self.in_band(leg.waypoint - other.waypoint);
        }
        let horizon = leg.arrival.max(other.arrival.saturating_sub(other.step));
        (0..=horizon).all(|t| {
            self.in_band(
                leg.position_at(t, self.speed) - other.position_at(other.step + t, self.speed),
            )
        })
    }
}

/// A point uniform in the arena `[0, side)²`.
pub(crate) fn uniform<R: Rng + ?Sized>(rng: &mut R, side: f64) -> Vector2<f64> {
    Vector2::new(rng.random::<f64>(), rng.random::<f64>()) * side
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn random_agents(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vector2<f64>> {
        (0..n).map(|_| uniform(rng, 1.0)).collect()
    }

    /// Runs `episodes` episodes with agents on random walks (agents may leave the arena) and
    /// checks guarantees 1–3 at every decision step and every pick. Returns (picks, fallbacks).
    fn check_guarantees(config: &TaskConfig, episodes: u64) -> (usize, usize) {
        let r = config.radio_range;
        let mut picks = 0;
        let mut fallbacks = 0;
        for seed in 0..episodes {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut agents = random_agents(&mut rng, config.agents);
            let mut targets = Targets::place(config, &agents, &mut rng);
            let check_picks = |targets: &Targets, agents: &[Vector2<f64>], picks: &mut usize| {
                for (k, pick) in targets.last_picks().iter().enumerate() {
                    if *pick == Some(Pick::Sampled) {
                        *picks += 1;
                        let w = targets.waypoints()[k];
                        let side = 0.0..config.arena_side;
                        assert!(side.contains(&w.x) && side.contains(&w.y), "{w}");
                        assert!(agents.iter().all(|&a| (a - w).norm() > r), "seed {seed}");
                    }
                }
            };
            if targets.fallbacks() == 0 {
                for p in targets.positions() {
                    assert!(agents.iter().all(|&a| (a - p).norm() > r), "seed {seed}");
                }
            }
            check_picks(&targets, &agents, &mut picks);
            let mut previous = targets.positions();
            for _ in 0..config.episode_steps {
                let [t1, t2] = targets.positions();
                assert!(
                    targets.in_band(t1 - t2),
                    "seed {seed}: distance {}",
                    (t1 - t2).norm()
                );
                for a in &mut agents {
                    *a += (uniform(&mut rng, 1.0) - Vector2::new(0.5, 0.5)) * 0.12;
                }
                targets.advance(&agents, &mut rng);
                check_picks(&targets, &agents, &mut picks);
                for (now, before) in targets.positions().iter().zip(previous) {
                    assert!((now - before).norm() <= config.target_speed * (1.0 + 1e-12));
                }
                previous = targets.positions();
            }
            fallbacks += targets.fallbacks();
        }
        (picks, fallbacks)
    }

    #[test]
    fn guarantees_hold_with_the_defaults_and_fallbacks_are_rare() {
        let (picks, fallbacks) = check_guarantees(&TaskConfig::default(), 2000);
        println!("{picks} sampled picks, {fallbacks} fallbacks");
        assert!(picks > 10_000, "{picks}");
        assert!(
            fallbacks * 1000 <= picks,
            "{fallbacks} fallbacks in {picks} picks"
        );
    }

    /// The scale runs' tasks: the default's density at 5 to 20 agents, waypoints in the larger
    /// arena.
    #[test]
    fn guarantees_hold_at_the_default_density_up_to_twenty_agents() {
        for agents in [5, 10, 15, 20] {
            let config = TaskConfig::default().at_density_of(agents);
            let (picks, fallbacks) = check_guarantees(&config, 300);
            assert!(
                fallbacks * 100 <= picks,
                "N = {agents}: {fallbacks} fallbacks in {picks} picks"
            );
        }
    }

    #[test]
    fn guarantees_hold_for_other_sizes_speeds_and_pauses() {
        for (agents, speed, pause, range) in [
            (2, 0.05, 0, 0.2),
            (5, 0.02, 3, 0.15),
            (10, 0.1, 1, 0.1),
            (4, 0.3, 0, 0.3),
        ] {
            let config = TaskConfig {
                agents,
                target_speed: speed,
                target_pause_steps: pause,
                radio_range: range,
                ..TaskConfig::default()
            };
            check_guarantees(&config, 300);
        }
    }

    #[test]
    fn band_holds_through_fallbacks_when_agents_cover_the_arena() {
        // 49 agents on a 7×7 grid with range 0.2 leave no point of the arena out of range.
        let config = TaskConfig {
            agents: 49,
            ..TaskConfig::default()
        };
        let agents: Vec<Vector2<f64>> = (0..49)
            .map(|i| Vector2::new((i % 7) as f64 / 6.0, (i / 7) as f64 / 6.0))
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut targets = Targets::place(&config, &agents, &mut rng);
        assert_eq!(targets.last_picks(), [Some(Pick::Fallback); 2]);
        let start = targets.positions();
        assert!(targets.in_band(start[0] - start[1]));
        for _ in 0..50 {
            targets.advance(&agents, &mut rng);
            assert_eq!(targets.positions(), start);
        }
        // Placement, the two first picks, then one pick per target at the end of every pause.
        assert_eq!(
            targets.fallbacks(),
            1 + 2 + 2 * (50 / config.target_pause_steps)
        );
    }

    #[test]
    fn kept_at_picks_the_waypoints_keep_the_band_and_the_targets_may_meet_between() {
        let config = TaskConfig {
            target_band_kept: BandKept::AtPicks,
            ..TaskConfig::default()
        };
        let (mut steps, mut out_of_band, mut in_range_of_each_other) = (0, 0, 0);
        for seed in 0..300 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut targets = Targets::place(&config, &[], &mut rng);
            for _ in 0..config.episode_steps {
                let [w1, w2] = targets.waypoints();
                assert!(targets.in_band(w1 - w2), "seed {seed}");
                let [t1, t2] = targets.positions();
                steps += 1;
                out_of_band += usize::from(!targets.in_band(t1 - t2));
                in_range_of_each_other += usize::from((t1 - t2).norm() <= config.radio_range);
                targets.advance(&[], &mut rng);
            }
        }
        // scripts/kinematic.py --band at-picks: about 6 % of steps have the targets linked.
        println!("{out_of_band} of {steps} steps out of band, {in_range_of_each_other} linked");
        assert!(
            in_range_of_each_other * 50 > steps,
            "{in_range_of_each_other} of {steps}"
        );
        assert!(out_of_band > in_range_of_each_other);
    }

    #[test]
    fn a_target_pauses_on_arrival_then_moves_on() {
        let config = TaskConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut targets = Targets::place(&config, &[], &mut rng);
        let leg = targets.legs()[0];
        let arrival = leg.arrival;
        for _ in 0..arrival {
            targets.advance(&[], &mut rng);
        }
        let waypoint = targets.waypoints()[0];
        assert_eq!(targets.positions()[0], waypoint);
        // The target stands still at its waypoint for the pause; T2 may pick in between, T1 not.
        for _ in 0..config.target_pause_steps {
            assert_eq!(targets.last_picks()[0], None);
            targets.advance(&[], &mut rng);
            assert_eq!(targets.positions()[0], waypoint);
        }
        assert_eq!(targets.last_picks()[0], Some(Pick::Sampled));
        targets.advance(&[], &mut rng);
        let moved = (targets.positions()[0] - waypoint).norm();
        assert!((moved - config.target_speed).abs() < 1e-12 || targets.legs()[0].arrival <= 1);
    }

    #[test]
    fn arrival_step_is_exact() {
        assert_eq!(arrival_step(0.0, 0.02), 0);
        assert_eq!(arrival_step(0.02, 0.02), 1);
        assert_eq!(arrival_step(0.021, 0.02), 2);
        assert_eq!(arrival_step(0.3, 0.1), 3);
        for k in 0..200 {
            let length = k as f64 * 0.0137;
            let a = arrival_step(length, 0.02);
            assert!(a as f64 * 0.02 >= length);
            assert!(a == 0 || ((a - 1) as f64) * 0.02 < length);
        }
    }

    #[test]
    fn same_seed_same_targets() {
        let config = TaskConfig::default();
        let agents = [Vector2::new(0.5, 0.5)];
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut t = Targets::place(&config, &agents, &mut rng);
            (0..100)
                .map(|_| {
                    t.advance(&agents, &mut rng);
                    t.positions()
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(11), run(11));
        assert_ne!(run(11), run(12));
    }
}
