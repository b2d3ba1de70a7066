//! The seed's platoon: local views and assume-guarantee ordering.
//!
//! `n` cars drive in a line; car `n - 1` is the leader (an outsider of the
//! coalition), car `i < n - 1` follows car `i + 1` at gap `d_i`. Car `i`
//! sees only `(v_i, v_{i+1}, d_i)` and must keep `φ_i = G (0 < d_i < 200)`;
//! the platoon's specification is `φ = ∧_i φ_i`. Every car picks an
//! acceleration in `{-2, 0, 2}` m/s².
//!
//! # Discretisation (exact, not an abstraction)
//!
//! Time step 1 s, speeds in `{0, 2, …, v_max}` m/s, distances in whole
//! metres. With an even speed and an acceleration of ±2 m/s² over 1 s the
//! kinematics stay on the grid: the effective acceleration is
//! `a' = clamp(v + a, 0, v_max) - v` (a car neither reverses nor exceeds
//! `v_max`), the new speed `v + a'` and the distance covered `v + a'/2`.
//! Actuation is imprecise: whenever a car changes speed (`a' ≠ 0`) the
//! distance it covers is off by `w ∈ {-1, 0, +1}` m with probabilities
//! `1/4, 1/2, 1/4`. The gap follows `d' = d + x_{i+1} - x_i`; a gap `≤ 0`
//! (collision) or `≥ 200` (platoon broken) is a violation and is recorded
//! in the absorbing local states `d = 0` and `d = 200` (label `gap_bad`).
//!
//! # Local games and the assume-guarantee order
//!
//! Car `i`'s local game has states `(v_i, v_{i+1}, d_i)` and two agents:
//! car `i` (the coalition) and its front car (the others). Because the
//! triple evolves from `(a_i, a_{i+1})` alone, the local game is exact for
//! car `i`'s view, and its winning region is sound for the platoon whatever
//! the rest does — as long as the front car only plays what the local game
//! lets it play. Shields are computed front to back,
//! `⟨∧_{j>i} φ_j⟩ M^i ⟨φ_i⟩`: the car behind the leader assumes nothing of
//! the leader (all three accelerations at every speed); car `i` assumes of
//! car `i + 1` only what car `i + 1`'s certified table guarantees, projected
//! on what car `i` sees: `A_{i+1}(v) = ∪ { M_{i+1}(w) | w winning, v_{i+1}(w) = v }`.
//! That is sound because a shielded car stays in its winning region and
//! plays in its mask (its guarantee); no reliance is circular, since car
//! `i + 1`'s shield never depends on the cars behind it.

use shield_core::writer::OwnedBody;
use shield_core::{Shield, Table};

use super::coalition::Coalition;
use super::game::{Agent, Game, GameBuilder};
use super::spec::invariant_dfa;
use super::tables::{agent_bodies, index_by_classes, Indexing, TableOptions};
use super::{synthesize, MultiError, MultiSynthesis};
use crate::pipeline::QuotientMode;

/// The accelerations, in m/s², by action index.
pub const ACCELS: [i32; 3] = [-2, 0, 2];
/// Action names by index.
pub const ACTION_NAMES: [&str; 3] = ["dec", "keep", "acc"];
/// The upper gap bound of `φ_i`: `d_i < 200` m.
pub const D_MAX: i32 = 200;
/// The label of the violating local states.
pub const BAD_LABEL: &str = "gap_bad";
/// The variables of a follower's local view, in the order its table's
/// encoder reads them (`Shield::observe_valuation(&[v, v_front, d])`): its
/// speed, its front car's speed (m/s) and the gap (m).
pub const VIEW_VARIABLES: [&str; 3] = ["v", "v_front", "d"];

/// Platoon dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlatoonConfig {
    /// Number of cars, leader included (3 to 5 in the examples).
    pub cars: usize,
    /// Top speed in m/s (even).
    pub v_max: i32,
    /// Initial speed of every car, m/s (even, at most `v_max`).
    pub v0: i32,
    /// Initial gap between consecutive cars, m (`0 < d0 < 200`).
    pub d0: i32,
    /// Whether the tables are indexed by row classes of local states (the
    /// default, `auto`) or by local states (`off`).
    pub quotient: QuotientMode,
}

impl Default for PlatoonConfig {
    fn default() -> Self {
        PlatoonConfig {
            cars: 4,
            v_max: 20,
            v0: 10,
            d0: 50,
            quotient: QuotientMode::Auto,
        }
    }
}

impl PlatoonConfig {
    /// Number of speed levels `v_max / 2 + 1`.
    pub fn levels(&self) -> usize {
        (self.v_max / 2 + 1) as usize
    }

    /// Number of local states `levels² × (D_MAX + 1)`.
    pub fn local_states(&self) -> u32 {
        (self.levels() * self.levels() * (D_MAX as usize + 1)) as u32
    }

    /// The local state index of `(v, v_front, d)` (speeds in m/s; `d` is
    /// clamped into the sinks `0` and `D_MAX`).
    pub fn local_index(&self, v: i32, v_front: i32, d: i32) -> u32 {
        let l = self.levels() as u32;
        let d = d.clamp(0, D_MAX) as u32;
        ((v / 2) as u32 * l + (v_front / 2) as u32) * (D_MAX as u32 + 1) + d
    }

    /// The `(v, v_front, d)` of a local state index.
    pub fn local_state(&self, idx: u32) -> (i32, i32, i32) {
        let l = self.levels() as u32;
        let d = idx % (D_MAX as u32 + 1);
        let rest = idx / (D_MAX as u32 + 1);
        (((rest / l) * 2) as i32, ((rest % l) * 2) as i32, d as i32)
    }

    fn check(&self) -> Result<(), MultiError> {
        if !(2..=8).contains(&self.cars) || self.v_max < 2 || self.v_max % 2 != 0 || self.v_max > 60
        {
            return Err(MultiError::Spec(format!(
                "platoon of {} cars with v_max {} m/s: need 2..=8 cars and an even v_max in 2..=60",
                self.cars, self.v_max
            )));
        }
        Ok(())
    }

    /// One car's kinematics: new speed and the distance covered for each
    /// noise outcome, with probabilities.
    pub fn kinematics(&self, v: i32, action: usize) -> (i32, Vec<(i32, f64)>) {
        let v2 = (v + ACCELS[action]).clamp(0, self.v_max);
        let a_eff = v2 - v;
        let base = v + a_eff / 2;
        let moves = if a_eff == 0 {
            vec![(base, 1.0)]
        } else {
            vec![(base - 1, 0.25), (base, 0.5), (base + 1, 0.25)]
        };
        (v2, moves)
    }
}

/// The local game of one follower: agent 0 is the follower, agent 1 its
/// front car, which may play `front_assumption[level]` at speed level
/// `level` (all actions where the mask is 0 or when `None`).
pub fn local_game(
    config: &PlatoonConfig,
    follower: &str,
    front: &str,
    front_assumption: Option<&[u32]>,
) -> Result<Game, MultiError> {
    config.check()?;
    let actions: Vec<String> = ACTION_NAMES.iter().map(|s| s.to_string()).collect();
    let agents = vec![
        Agent {
            name: follower.to_string(),
            actions: actions.clone(),
        },
        Agent {
            name: front.to_string(),
            actions,
        },
    ];
    let n = config.local_states();
    let mut b = GameBuilder::new(agents, n);
    for idx in 0..n {
        let (v, vf, d) = config.local_state(idx);
        let bad = d == 0 || d == D_MAX;
        let front_mask = front_assumption
            .and_then(|a| a.get((vf / 2) as usize).copied())
            .filter(|&m| m != 0)
            .unwrap_or(0b111);
        b.state(&[0b111, front_mask], |joint| {
            if bad {
                return Ok(vec![(idx, 1.0)]);
            }
            let (v2, mine) = config.kinematics(v, joint[0] as usize);
            let (vf2, theirs) = config.kinematics(vf, joint[1] as usize);
            let mut out = Vec::with_capacity(9);
            for &(xf, pf) in &theirs {
                for &(x, p) in &mine {
                    out.push((config.local_index(v2, vf2, d + xf - x), p * pf));
                }
            }
            Ok(out)
        })?;
    }
    b.label(BAD_LABEL, |s| {
        let d = s % (D_MAX as u32 + 1);
        d == 0 || d == D_MAX as u32
    });
    // A table's encoder reads the local view: own speed, the front car's
    // speed, the gap.
    b.valuations(crate::model::Valuations {
        names: VIEW_VARIABLES.iter().map(|n| n.to_string()).collect(),
        values: (0..n)
            .flat_map(|idx| {
                let (v, vf, d) = config.local_state(idx);
                [v, vf, d]
            })
            .collect(),
    });
    // The platoon starts with equal speeds and gaps; the product explores
    // every local state reachable from there under any behaviour.
    b.initial(vec![config.local_index(config.v0, config.v0, config.d0)]);
    b.finish()
}

/// The shield of one follower.
#[derive(Debug, Clone)]
pub struct CarShield {
    /// The car's index (`0..cars - 1`).
    pub car: usize,
    /// The local game it was computed on.
    pub game: Game,
    /// What it assumed of its front car, per speed level (action masks).
    pub assumption: Vec<u32>,
    /// The synthesis result.
    pub synthesis: MultiSynthesis,
    /// The table body (agent section: car index, number of followers, name),
    /// with the state encoder of the local view ([`VIEW_VARIABLES`]).
    pub body: OwnedBody,
    /// How the table is indexed (rows, encoder).
    pub indexing: Indexing,
}

impl CarShield {
    /// What this car guarantees to the car behind it, projected on that
    /// car's view (its own speed): the union of its masks over the winning
    /// local states of each speed level.
    pub fn guarantee(&self, config: &PlatoonConfig) -> Vec<u32> {
        let mut g = vec![0u32; config.levels()];
        let p = &self.synthesis.product;
        for id in 0..p.num_states() {
            let (v, _, _) = config.local_state(p.game_state[id as usize]);
            g[(v / 2) as usize] |= self.synthesis.decentralised.mask(id, 0, 1);
        }
        g
    }
}

/// The name of car `i`.
pub fn car_name(i: usize) -> String {
    format!("car{i}")
}

/// Computes the followers' shields front to back (see the module docs).
/// The result is indexed by car (`result[i]` is car `i`'s shield).
pub fn compile(config: &PlatoonConfig) -> Result<Vec<CarShield>, MultiError> {
    config.check()?;
    let followers = config.cars - 1;
    let dfa = invariant_dfa(&[BAD_LABEL.to_string()])?;
    let mut shields: Vec<CarShield> = Vec::with_capacity(followers);
    let mut assumption = vec![0b111u32; config.levels()];
    for i in (0..followers).rev() {
        let game = local_game(config, &car_name(i), &car_name(i + 1), Some(&assumption))?;
        let coalition = Coalition::new(&game, vec![0])?;
        let synthesis = synthesize(&game, &dfa, coalition)?;
        let mut bodies = agent_bodies(
            &game,
            &dfa,
            &synthesis.product,
            &synthesis.coalition,
            &synthesis.decentralised,
            &TableOptions::default(),
        )?;
        let mut body = bodies
            .pop()
            .ok_or_else(|| MultiError::Malformed("no table".into()))?;
        body.agent = Some((i as u32, followers as u32, car_name(i)));
        // Braking is the fail-safe of a car.
        body.fail_safe = 0;
        let indexing = index_by_classes(&game, std::slice::from_mut(&mut body), config.quotient)?;
        let shield = CarShield {
            car: i,
            game,
            assumption: assumption.clone(),
            synthesis,
            body,
            indexing,
        };
        assumption = shield.guarantee(config);
        shields.push(shield);
    }
    shields.reverse();
    Ok(shields)
}

/// Leader behaviour in [`simulate`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Leader {
    /// Uniformly random accelerations.
    Random,
    /// Tries to break the platoon: brakes when the car behind is close,
    /// accelerates when it is far, random otherwise.
    Adversarial,
}

/// What a simulation observed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SimReport {
    /// Steps simulated.
    pub steps: u64,
    /// Steps after which some gap was `≤ 0`.
    pub collisions: u64,
    /// Steps after which some gap was `≥ 200`.
    pub gap_breaks: u64,
    /// Steps in which a shield had no allowed action (out of its region).
    pub shield_empty: u64,
    /// Smallest and largest gap seen.
    pub min_gap: i32,
    /// Largest gap seen.
    pub max_gap: i32,
}

/// SplitMix64: a small, seeded, reproducible generator for simulations.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A uniform integer below `n` (`n > 0`).
    pub fn below(&mut self, n: u32) -> u32 {
        (((self.next_u64() >> 32) * n as u64) >> 32) as u32
    }
}

/// Simulates the platoon for `steps` steps from all speeds `config.v0` and
/// all gaps `config.d0`. With `tables` (one per follower, by car index) every follower
/// picks uniformly among the actions its [`Shield`] allows, observing its
/// local view; without, every follower picks uniformly among all actions.
/// After a violation the platoon restarts from the initial configuration.
pub fn simulate(
    config: &PlatoonConfig,
    tables: Option<&[Table<'_>]>,
    leader: Leader,
    steps: u64,
    seed: u64,
) -> SimReport {
    let (v0, d0) = (config.v0, config.d0);
    let n = config.cars;
    let followers = n - 1;
    let mut rng = SplitMix64(seed);
    let mut shields: Vec<Shield<'_, '_>> = tables
        .map(|t| t.iter().map(Shield::new).collect())
        .unwrap_or_default();
    let mut v = vec![v0; n];
    let mut d = vec![d0; followers];
    let mut report = SimReport {
        min_gap: d0,
        max_gap: d0,
        ..Default::default()
    };
    let mut actions = vec![1usize; n];
    let mut moved = vec![0i32; n];
    for _ in 0..steps {
        report.steps += 1;
        for i in 0..followers {
            actions[i] = match shields.get_mut(i) {
                Some(sh) => {
                    // The table's encoder maps the local view to its row.
                    sh.observe_valuation(&[v[i], v[i + 1], d[i].clamp(0, D_MAX)]);
                    let allowed = sh.allowed();
                    if allowed.is_empty() {
                        report.shield_empty += 1;
                        sh.table().fail_safe() as usize
                    } else {
                        let k = rng.below(allowed.len() as u32) as usize;
                        allowed.iter().nth(k).unwrap_or(0) as usize
                    }
                }
                None => rng.below(3) as usize,
            };
        }
        let behind = d[followers - 1];
        actions[n - 1] = match leader {
            Leader::Random => rng.below(3) as usize,
            Leader::Adversarial if behind < 30 => 0,
            Leader::Adversarial if behind > 170 => 2,
            Leader::Adversarial => rng.below(3) as usize,
        };
        for c in 0..n {
            let (v2, moves) = config.kinematics(v[c], actions[c]);
            // Noise: -1, 0, +1 with 1/4, 1/2, 1/4 when the speed changes.
            let x = if moves.len() == 1 {
                moves[0].0
            } else {
                match rng.below(4) {
                    0 => moves[0].0,
                    3 => moves[2].0,
                    _ => moves[1].0,
                }
            };
            v[c] = v2;
            moved[c] = x;
        }
        let mut violated = false;
        for i in 0..followers {
            d[i] += moved[i + 1] - moved[i];
            report.min_gap = report.min_gap.min(d[i]);
            report.max_gap = report.max_gap.max(d[i]);
            if d[i] <= 0 {
                report.collisions += 1;
                violated = true;
            } else if d[i] >= D_MAX {
                report.gap_breaks += 1;
                violated = true;
            }
        }
        if violated {
            v.fill(v0);
            d.fill(d0);
            for s in &mut shields {
                s.reset();
            }
        }
    }
    report
}
