//! The outcome of a closed-form mode, remembered by its inputs.
//!
//! Why: once a drive reaches its periodic steady state, the state at a
//! mode start, measured from the slider (the origin the closed form works
//! from), repeats to the bit from period to period (the Table 1 device
//! meets 47 distinct mode starts over 20,000 cycles). The closed form is a
//! pure function of that state, the mode, the segment's piece and the
//! engine's velocity floor, so its outcome (the event, or none, and the
//! state there, from the same origin) is looked up, not recomputed: bit
//! for bit what the computation gives, with the same counts of work.
//!
//! The table is direct-mapped with a fixed number of slots: a colliding
//! entry replaces the one there, so memory does not grow with the run.
//! Where nothing repeats (a slide that gains speed every cycle), lookups
//! would only cost: after [`MISSES_BEFORE_SAMPLING`] misses in a row only
//! one mode start in [`SAMPLE_EVERY`] is tried, until one hits again.

use crate::drive::Piece;
use crate::model::Guard;
use crate::vocabulary::{Mode, PhysState};

/// Slots of the table (a power of two).
const SLOTS: usize = 1 << 10;

/// Misses in a row after which lookups are sampled.
const MISSES_BEFORE_SAMPLING: u32 = 64;

/// While sampled, one mode start in this many is tried: a prime, so that
/// the samples go round every phase of a period of a few mode starts.
const SAMPLE_EVERY: u32 = 61;

/// Everything a closed-form mode's outcome depends on, as bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Key([u64; 16]);

impl Key {
    /// The inputs of `mode` from local time `s` on `piece` (its segment:
    /// every period's piece of a segment has the same shape, and the
    /// shape's fields are in the key too), with `state` measured from the
    /// origin, the mode started at `mode_start`, and the velocity floor.
    pub fn new(
        mode: Mode,
        piece: &Piece,
        s: f64,
        mode_start: f64,
        state: &PhysState,
        velocity_floor: f64,
    ) -> Self {
        let tag = match mode {
            Mode::Stick => 0,
            Mode::SlipForward => 1,
            Mode::SlipBackward => 2,
        };
        Self([
            (piece.segment as u64) << 2 | tag,
            s.to_bits(),
            mode_start.to_bits(),
            velocity_floor.to_bits(),
            state.x1.to_bits(),
            state.v1.to_bits(),
            state.x2.to_bits(),
            state.v2.to_bits(),
            piece.length.to_bits(),
            piece.a.to_bits(),
            piece.b.to_bits(),
            piece.u_end.to_bits(),
            piece.v0.to_bits(),
            piece.tau.to_bits(),
            piece.inv_tau.to_bits(),
            piece.gain.to_bits(),
        ])
    }

    /// The key's slot, from the words that vary within a segment (mode,
    /// times, state; the piece's shape rarely does, and the full key is
    /// compared anyway): independent products summed, not a chain of them,
    /// since the lookup is on the hot path.
    #[inline]
    fn slot(&self) -> usize {
        const MIX: [u64; 8] = [
            0x9E37_79B9_7F4A_7C15,
            0xC2B2_AE3D_27D4_EB4F,
            0x1656_67B1_9E37_79F9,
            0x85EB_CA77_C2B2_AE63,
            0x27D4_EB2F_1656_67C5,
            0xFF51_AFD7_ED55_8CCD,
            0xC4CE_B9FE_1A85_EC53,
            0x9FB2_1C65_1E98_DF25,
        ];
        let h = self.0[..8].iter().zip(MIX).fold(0u64, |h, (&w, m)| {
            h.wrapping_add((w ^ (w >> 29)).wrapping_mul(m))
        });
        let h = (h ^ (h >> 32)).wrapping_mul(MIX[0]);
        (h >> (64 - SLOTS.trailing_zeros())) as usize
    }
}

/// A closed-form mode's outcome.
#[derive(Debug, Clone, Copy)]
pub struct Outcome {
    /// The guard that ends the mode, or none: the mode reaches the piece's end.
    pub guard: Option<Guard>,
    /// Local time of the event (the piece's length without one).
    pub se: f64,
    /// The state there, measured from the same origin as the key's.
    pub state: PhysState,
    /// Guard evaluations the computation counted.
    pub evaluations: u64,
}

#[cfg(test)]
thread_local! {
    /// Outcomes looked up on this thread (a test's proof that it exercised them).
    static HITS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// The table of outcomes.
#[derive(Debug, Default)]
pub struct Memo {
    slots: Vec<Option<(Key, Outcome)>>,
    /// Lookups in a row that missed.
    misses: u32,
    /// Mode starts passed over since the last sampled one.
    passed: u32,
}

impl Memo {
    /// Whether to look this mode start up (and remember its outcome).
    #[inline]
    pub fn worth_trying(&mut self) -> bool {
        if self.misses < MISSES_BEFORE_SAMPLING {
            return true;
        }
        self.passed += 1;
        if self.passed < SAMPLE_EVERY {
            return false;
        }
        self.passed = 0;
        true
    }

    /// The outcome stored for `key`, if any.
    #[inline]
    pub fn get(&mut self, key: &Key) -> Option<Outcome> {
        match self.slots.get(key.slot()) {
            Some(Some((k, outcome))) if k == key => {
                #[cfg(test)]
                HITS.with(|hits| hits.set(hits.get() + 1));
                self.misses = 0;
                Some(*outcome)
            }
            _ => {
                self.misses = self.misses.saturating_add(1);
                None
            }
        }
    }

    /// Stores `outcome` for `key`, replacing whatever held its slot.
    pub fn insert(&mut self, key: Key, outcome: Outcome) {
        if self.slots.is_empty() {
            self.slots = vec![None; SLOTS];
        }
        let slot = key.slot();
        self.slots[slot] = Some((key, outcome));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn key(x1: f64) -> Key {
        let piece = crate::drive::Drive::new(&Scenario::table1().drive, &Scenario::table1().piezo)
            .first_piece();
        let state = PhysState {
            x1,
            v1: -0.3,
            x2: 0.0,
            v2: 0.2,
        };
        Key::new(Mode::SlipForward, &piece, 0.0, 0.0, &state, 0.0)
    }

    fn outcome(se: f64) -> Outcome {
        Outcome {
            guard: None,
            se,
            state: PhysState::default(),
            evaluations: 3,
        }
    }

    #[test]
    fn an_outcome_is_found_only_under_its_own_key() {
        let mut memo = Memo::default();
        assert!(memo.get(&key(1e-7)).is_none());
        memo.insert(key(1e-7), outcome(1e-4));
        assert_eq!(memo.get(&key(1e-7)).map(|o| o.se), Some(1e-4));
        // One ulp apart, or a zero's sign, is another key.
        assert!(
            memo.get(&key(f64::from_bits(1e-7f64.to_bits() + 1)))
                .is_none()
        );
        let (plus, minus) = (key(0.0), key(-0.0));
        assert_ne!(plus, minus);
        memo.insert(plus, outcome(2e-4));
        assert!(memo.get(&minus).is_none());
    }

    /// A report's figures as JSON (which tells `-0.0` from `0.0`), less the wall time.
    fn figures(r: &crate::Report) -> serde_json::Value {
        let mut v = serde_json::to_value(r).unwrap();
        v["stats"].as_object_mut().unwrap().remove("wall_time_s");
        v
    }

    #[test]
    fn remembered_outcomes_give_the_walked_run_to_the_bit() {
        // A recording observer needs the way through each mode, so it
        // bypasses the table: the same run, every outcome computed. Table 1
        // settles into a periodic state whose mode starts repeat, so most
        // lookups hit there; slides through impulses, a finite rise, a split
        // RC transient and a backward drive on asymmetric friction vary what
        // repeats and when.
        let table1 = || {
            let mut s = Scenario::table1();
            s.solver.engine = crate::scenario::EngineKind::Exact;
            s
        };
        let mut cases = Vec::new();
        let mut s = table1();
        s.drive.cycles = 2000;
        cases.push(("table1", s));
        let mut s = table1();
        s.environment.incline = -0.5;
        s.drive.cycles = 200;
        cases.push(("slide", s));
        let mut s = table1();
        s.drive.rise_fraction = 0.05;
        s.drive.cycles = 500;
        cases.push(("rise", s));
        let mut s = table1();
        s.piezo.resistance = 1.0;
        s.piezo.capacitance = 1e-12;
        s.drive.cycles = 500;
        cases.push(("split transient", s));
        let mut s = table1();
        s.drive.direction = crate::scenario::DriveDirection::Backward;
        s.friction.mu_static_backward = Some(0.2);
        s.friction.mu_kinetic_backward = Some(0.15);
        s.drive.cycles = 500;
        cases.push(("backward", s));
        for (what, s) in cases {
            let before = HITS.with(std::cell::Cell::get);
            let looked_up = crate::run(&s).unwrap();
            let hits = HITS.with(std::cell::Cell::get) - before;
            let (walked, _) = crate::run_with_trajectory(&s).unwrap();
            assert_eq!(figures(&looked_up), figures(&walked), "{what}");
            if what == "slide" {
                // Sliding down, the slider gains speed every cycle: no
                // mode start repeats, and every outcome is computed.
                assert_eq!(hits, 0, "{what}");
            } else {
                assert!(hits > 0, "{what}: no outcome was looked up");
            }
            if what == "table1" {
                // Three mode starts a cycle (slip, reversal, stick), and
                // the settled period repeats them: all but the first
                // cycles' and a few dozen rounding variants hit.
                let starts = 3 * s.drive.cycles;
                assert!(hits * 10 > 9 * starts, "{what}: {hits} hits of {starts}");
            }
        }
    }

    #[test]
    fn every_input_of_a_mode_is_in_its_key() {
        // One ulp more in any input, or another mode or segment, is another key.
        let piece = crate::drive::Drive::new(&Scenario::table1().drive, &Scenario::table1().piezo)
            .first_piece();
        let state = PhysState {
            x1: -5.8e-8,
            v1: -0.28,
            x2: 0.0,
            v2: 0.21,
        };
        let base = Key::new(Mode::SlipForward, &piece, 1e-4, 1e-4, &state, 1e-20);
        let up = |x: f64| f64::from_bits(x.to_bits() + 1);
        let mut keys = vec![
            Key::new(Mode::SlipBackward, &piece, 1e-4, 1e-4, &state, 1e-20),
            Key::new(Mode::SlipForward, &piece, up(1e-4), 1e-4, &state, 1e-20),
            Key::new(Mode::SlipForward, &piece, 1e-4, up(1e-4), &state, 1e-20),
            Key::new(Mode::SlipForward, &piece, 1e-4, 1e-4, &state, up(1e-20)),
        ];
        for i in 0..4 {
            let mut st = state;
            let field = match i {
                0 => &mut st.x1,
                1 => &mut st.v1,
                2 => &mut st.x2,
                _ => &mut st.v2,
            };
            *field = up(*field);
            keys.push(Key::new(Mode::SlipForward, &piece, 1e-4, 1e-4, &st, 1e-20));
        }
        for i in 0..9 {
            let mut p = piece;
            match i {
                0 => p.segment += 1,
                1 => p.length = up(p.length),
                2 => p.a = up(p.a),
                3 => p.b = up(p.b),
                4 => p.u_end = up(p.u_end),
                5 => p.v0 = up(p.v0),
                6 => p.tau = up(p.tau),
                7 => p.inv_tau = up(p.inv_tau),
                _ => p.gain = up(p.gain),
            }
            keys.push(Key::new(Mode::SlipForward, &p, 1e-4, 1e-4, &state, 1e-20));
        }
        let mut memo = Memo::default();
        memo.insert(base, outcome(1e-4));
        for (i, key) in keys.iter().enumerate() {
            assert_ne!(*key, base, "input {i}");
            assert!(memo.get(key).is_none(), "input {i}");
        }
    }

    #[test]
    fn lookups_are_sampled_after_a_run_of_misses_until_one_hits() {
        let mut memo = Memo::default();
        memo.insert(key(1.0), outcome(1e-4));
        for i in 0..MISSES_BEFORE_SAMPLING {
            assert!(memo.worth_trying());
            assert!(memo.get(&key(f64::from(i) + 2.0)).is_none());
        }
        // One in SAMPLE_EVERY from now on ...
        let tried = (0..3 * SAMPLE_EVERY)
            .filter(|_| memo.worth_trying())
            .count();
        assert_eq!(tried, 3);
        // ... until a sample hits: then every mode start again.
        assert!(memo.get(&key(1.0)).is_some());
        assert!((0..10).all(|_| memo.worth_trying()));
    }

    #[test]
    fn the_table_never_grows_past_its_slots() {
        let mut memo = Memo::default();
        for i in 0..4 * SLOTS {
            memo.insert(key(i as f64 * 1e-9), outcome(1e-4));
        }
        assert_eq!(memo.slots.len(), SLOTS);
    }
}
