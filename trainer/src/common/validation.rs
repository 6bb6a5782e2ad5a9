//! Selection that generalises: the fixed validation set of starts on which
//! `glider train` scores every evaluated network (its `evals.csv` rows and
//! `--keep-best`), and the score.
//!
//! The set holds `validation_starts` (every algorithm's config) starts drawn from the
//! training start distribution ([`glider_core::training_start`]: x0 ~
//! U(−10, 10), θ0 ~ U(−π, π), u, v ~ U(−0.1, 0.1)) with a generator seeded
//! by `validation_seed` on a stream of its own, so it is fixed for
//! the whole run and shares no draw with the training generator (seeded by
//! `seed` on stream 0) nor with the test set of
//! `glider robustness --starts train` (seed [`TEST_SEED`]). When the run
//! randomises the model (`randomize_model`), each validation
//! flight also has its own fixed factors ξ on Ψ, drawn from the same
//! log-normal as training's.
//!
//! Every validation flight is a deterministic flight of the exported policy
//! through `policy-runtime`'s controller ([`crate::flight::eval::fly_from`]), the
//! flight `glider eval` makes.
//!
//! The score ([`Score`], lower is better, compared field by field):
//! 1. the number of validation flights *not* landed within |x_T − 100| ≤ 1
//!    and |θ_T − 45°| ≤ 5°;
//! 2. whether the origin flight (the one the paper's figures are given for)
//!    misses the landing tolerance 0.1 and 1° (0 within, 1 landed outside,
//!    2 not landed); with `--select-origin-precise` (`run.json`'s
//!    `select_origin_precise`, [`Selection::origin_precise`]) the tolerance
//!    is the paper's 0.01 and 0.5°;
//! 3. with a confirmation set (`validation_confirm` > 0 starts drawn after
//!    the validation set's, [`confirmation_set`]), flown only for networks
//!    with no validation miss: its flights not within 1 and 5° — so that
//!    among the networks a small set cannot tell apart (all perfect on it),
//!    the one that generalises best is kept, not the luckiest;
//! 4. with `--select-precise` (`run.json`'s `select_precise`), the
//!    validation flights *not* within the paper's landing precision
//!    |x_T − 100| ≤ 0.01 and |θ_T − 45°| ≤ 0.5° ([`Score::precise_misses`];
//!    0 for every network otherwise) — so that a network landing at the
//!    paper's precision is kept over a faster or cheaper one that lands
//!    only within 1 and 5°;
//! 5. the mean T (time task) or E (energy task) of the validation flights
//!    within 1 and 5°;
//! 6. the mean error max(|x_T − 100|, |θ_T − 45°|/5°) of all validation
//!    flights (a flight that did not land counts [`MISS_ERROR`]).
//!
//! With `validation_starts = 0` the score is the origin flight's alone, as
//! before the validation set: within 0.1 and 1° the least T or E, else the
//! distance to that tolerance max(|x_T − 100|/0.1, |θ_T − 45°|/1°).

use crate::common::randomize::lognormal_factor;
use crate::common::AlgoConfig;
use crate::flight::eval::{fly_from, fly_with_from, EvalError, Flight, Precision};
use glider_core::{training_start, Outcome, State};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Default number of validation starts.
pub const DEFAULT_VALIDATION_STARTS: usize = 32;
/// Default seed of the validation set.
pub const DEFAULT_VALIDATION_SEED: u64 = 2_000_003;
/// The default seed of `glider robustness` (its `--starts train` flights are
/// the test set); a run refuses it as its validation seed.
pub const TEST_SEED: u64 = 1_000_003;
/// Most validation starts a config may ask for.
pub const MAX_VALIDATION_STARTS: usize = 4096;
/// The stream of the validation generator ("VALIDATE" in ASCII): never the
/// training generator's stream 0.
const VALIDATION_STREAM: u64 = 0x5641_4C49_4441_5445;
/// The paper's landing tolerance in x (§5: "within tolerance Δx_T ≈ 0.01").
pub const PAPER_DX: f64 = 0.01;
/// The paper's perching tolerance in degrees (§5: "Δθ_T ≈ 0.5°").
pub const PAPER_DTHETA_DEG: f64 = 0.5;
/// The error a validation flight that did not land counts in [`Score::err`].
pub const MISS_ERROR: f64 = 1000.0;

/// One validation flight's start and model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidationStart {
    /// The start state.
    pub state: State<f64>,
    /// The factors on A, B, μ, ν, C_T, C_R (all 1 unless the run randomises
    /// the model).
    pub xi: [f64; 6],
}

/// The validation set of a run: a function of the config's
/// `validation_seed`, `validation_starts` and `randomize_model` only.
pub fn validation_set<C: AlgoConfig>(cfg: &C) -> Vec<ValidationStart> {
    let cfg = cfg.shared();
    starts(cfg, cfg.validation_starts).0
}

/// The confirmation set of a run (`validation_confirm` starts): the starts
/// the validation generator draws after the validation set's, so disjoint
/// from it, and the validation set is the same with or without it.
pub fn confirmation_set<C: AlgoConfig>(cfg: &C) -> Vec<ValidationStart> {
    let cfg = cfg.shared();
    let (_, mut rng) = starts(cfg, cfg.validation_starts);
    (0..cfg.validation_confirm)
        .map(|_| draw(&mut rng, cfg.randomize_model))
        .collect()
}

/// The first `n` starts of the validation generator, and the generator.
fn starts(cfg: &crate::common::Shared, n: usize) -> (Vec<ValidationStart>, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.validation_seed);
    rng.set_stream(VALIDATION_STREAM);
    let set = (0..n)
        .map(|_| draw(&mut rng, cfg.randomize_model))
        .collect();
    (set, rng)
}

fn draw(rng: &mut ChaCha8Rng, sigma: f64) -> ValidationStart {
    let u: [f64; 4] = std::array::from_fn(|_| rng.gen());
    let state = training_start(u);
    let xi = std::array::from_fn(|_| lognormal_factor(rng, sigma));
    ValidationStart { state, xi }
}

/// What a network did on the validation set (the `val_*` columns of
/// `evals.csv`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValidationSummary {
    /// Flights flown.
    pub flights: u32,
    /// Landed (touched the ground).
    pub landed: u32,
    /// Landed within |x_T − 100| ≤ 1.
    pub within_1: u32,
    /// Landed within |x_T − 100| ≤ 1 and |θ_T − 45°| ≤ 5°.
    pub within_1_5deg: u32,
    /// Landed within |x_T − 100| ≤ 0.1 and |θ_T − 45°| ≤ 1°.
    pub within_0_1_1deg: u32,
    /// Landed within |x_T − 100| ≤ 0.01 and |θ_T − 45°| ≤ 0.5° (the paper's
    /// precision, [`PAPER_DX`], [`PAPER_DTHETA_DEG`]; not an `evals.csv`
    /// column).
    #[serde(default)]
    pub within_0_01_0_5deg: u32,
    /// Mean T of the flights within 1 and 5° (NaN if none; `null` in JSON).
    pub mean_t: f64,
    /// Mean E of the flights within 1 and 5° (NaN if none).
    pub mean_e: f64,
    /// Mean of max(|x_T − 100|, |θ_T − 45°|/5°) over all flights
    /// ([`MISS_ERROR`] for one that did not land).
    pub mean_err: f64,
}

impl ValidationSummary {
    /// The summary of `flights` (`None`: refused by the controller, counted
    /// as not landed).
    pub fn of(flights: &[Option<Flight>]) -> Self {
        let landed = |f: &&Flight| f.outcome == Outcome::Landed.name();
        let ok: Vec<&Flight> = flights
            .iter()
            .flatten()
            .filter(|f| f.within(1.0, 5.0))
            .collect();
        let mean = |v: &dyn Fn(&Flight) -> f64| {
            if ok.is_empty() {
                f64::NAN
            } else {
                ok.iter().map(|f| v(f)).sum::<f64>() / ok.len() as f64
            }
        };
        let err = flights
            .iter()
            .map(|f| match f {
                Some(f) if landed(&f) => {
                    let dx = (f.x_t - 100.0).abs();
                    let dth = (f.theta_t_deg - 45.0).abs() / 5.0;
                    dx.max(dth).min(MISS_ERROR)
                }
                _ => MISS_ERROR,
            })
            .sum::<f64>();
        Self {
            flights: flights.len() as u32,
            landed: flights.iter().flatten().filter(landed).count() as u32,
            within_1: flights
                .iter()
                .flatten()
                .filter(|f| f.within(1.0, 360.0))
                .count() as u32,
            within_1_5deg: ok.len() as u32,
            within_0_1_1deg: flights
                .iter()
                .flatten()
                .filter(|f| f.within(0.1, 1.0))
                .count() as u32,
            within_0_01_0_5deg: flights
                .iter()
                .flatten()
                .filter(|f| f.within(PAPER_DX, PAPER_DTHETA_DEG))
                .count() as u32,
            mean_t: mean(&|f| f.t),
            mean_e: mean(&|f| f.e),
            mean_err: if flights.is_empty() {
                0.0
            } else {
                err / flights.len() as f64
            },
        }
    }

    /// The `val_*` fields of an `evals.csv` row, in [`EVAL_COLUMNS`] order.
    pub fn csv_fields(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{}",
            self.flights,
            self.landed,
            self.within_1,
            self.within_1_5deg,
            self.within_0_1_1deg,
            self.mean_t,
            self.mean_e,
            self.mean_err
        )
    }
}

/// The columns `evals.csv` has after the origin flight's
/// (`episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E`).
pub const EVAL_COLUMNS: &str =
    "val_flights,val_landed,val_within_1,val_within_1_5deg,val_within_0.1_1deg,val_mean_T,val_mean_E,val_mean_err";

/// Whether a network whose validation flights gave `val` is flown on a
/// confirmation set of `confirm` starts: only if it missed none of them.
pub fn needs_confirmation(val: &ValidationSummary, confirm: usize) -> bool {
    confirm > 0 && val.flights > 0 && val.within_1_5deg == val.flights
}

/// How `glider train` ranks its evaluated networks beyond the default order
/// (the module documentation). Both fields false is the default selection.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Selection {
    /// Rank the validation flights' misses of the paper's precision before
    /// the cost ([`Score::precise_misses`]; `--select-precise`).
    pub precise: bool,
    /// The origin flight's tier 0 ([`Score::origin`]) asks for the paper's
    /// precision, |x_T − 100| ≤ 0.01 and |θ_T − 45°| ≤ 0.5°, instead of 0.1
    /// and 1° (`--select-origin-precise`): among the networks that perch
    /// from every validation start, one whose origin flight lands at the
    /// paper's precision is kept over one that lands only within 0.1 and 1°,
    /// then the validation flights' mean cost decides.
    pub origin_precise: bool,
}

/// [`Score::origin`] of the origin flight `origin`: 0 within 0.1 and 1°,
/// 1 landed outside, 2 not landed.
pub fn origin_tier(origin: &Flight) -> u8 {
    origin_tier_selected(origin, Selection::default())
}

/// [`origin_tier`] under the selection `sel`: with
/// [`Selection::origin_precise`], tier 0 is the paper's 0.01 and 0.5°.
pub fn origin_tier_selected(origin: &Flight, sel: Selection) -> u8 {
    let (dx, dtheta) = if sel.origin_precise {
        (PAPER_DX, PAPER_DTHETA_DEG)
    } else {
        (0.1, 1.0)
    };
    if origin.within(dx, dtheta) {
        0
    } else if origin.outcome == Outcome::Landed.name() {
        1
    } else {
        2
    }
}

/// Whether the best score so far, `best`, can only be beaten by a network
/// whose origin flight is within the tolerance: it has no validation miss
/// and its own origin flight is within 0.1 and 1°. Every score of a network
/// whose origin flight misses the tolerance starts with (misses ≥ 0,
/// origin ≥ 1) and so compares greater.
pub fn best_leaves_origin_only(best: Option<&Score>) -> bool {
    best.is_some_and(|b| b.misses == 0 && b.origin == 0)
}

/// Whether the validation flights of a network whose origin flight is
/// `origin` can decide if it replaces `best` (a run with a validation set):
/// false only where [`best_leaves_origin_only`] and `origin` misses the
/// tolerance, so that the evaluation may skip them and select the same
/// network.
pub fn validation_can_matter(best: Option<&Score>, origin: &Flight, sel: Selection) -> bool {
    !(best_leaves_origin_only(best) && origin_tier_selected(origin, sel) > 0)
}

/// A network's score: lower is better, compared field by field (the
/// module documentation gives the order). Finite in every field, so that it
/// survives the run's JSON.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd, Serialize, Deserialize)]
pub struct Score {
    /// Validation flights not within 1 and 5°.
    pub misses: u32,
    /// The origin flight: 0 within 0.1 and 1°, 1 landed outside, 2 not landed.
    pub origin: u8,
    /// Confirmation flights not within 1 and 5° (0 without a confirmation
    /// set, or for a network not perfect on the validation set, which
    /// `misses` already ranks).
    #[serde(default)]
    pub confirm_misses: u32,
    /// With `--select-precise`, the validation flights not within the
    /// paper's 0.01 and 0.5° (0 otherwise, and without a validation set).
    #[serde(default)]
    pub precise_misses: u32,
    /// Mean T or E of the validation flights within 1 and 5° (f64::MAX if
    /// none); with no validation set, the origin flight's T or E if within
    /// 0.1 and 1°.
    pub cost: f64,
    /// Mean validation error ([`ValidationSummary::mean_err`]); with no
    /// validation set, the origin flight's distance to the tolerance.
    pub err: f64,
}

/// The score of a network whose origin flight is `origin` and whose
/// validation flights gave `val` (`energy`: the cost is E, else T).
pub fn score(origin: &Flight, val: &ValidationSummary, energy: bool) -> Score {
    score_confirmed(origin, val, None, energy)
}

/// [`score`] with the confirmation flights `confirm` of a network perfect
/// on the validation set (`None` otherwise, or without a confirmation set).
pub fn score_confirmed(
    origin: &Flight,
    val: &ValidationSummary,
    confirm: Option<&ValidationSummary>,
    energy: bool,
) -> Score {
    score_selected(origin, val, confirm, energy, Selection::default())
}

/// [`score_confirmed`] under the selection `sel`: with
/// [`Selection::precise`] it also ranks the validation flights' misses of the
/// paper's precision ([`Score::precise_misses`]), with
/// [`Selection::origin_precise`] the origin flight's tier asks for that
/// precision ([`origin_tier_selected`]).
pub fn score_selected(
    origin: &Flight,
    val: &ValidationSummary,
    confirm: Option<&ValidationSummary>,
    energy: bool,
    sel: Selection,
) -> Score {
    let origin_tier = origin_tier_selected(origin, sel);
    if val.flights == 0 {
        let cost = if energy { origin.e } else { origin.t };
        let dist = ((origin.x_t - 100.0).abs() / 0.1).max((origin.theta_t_deg - 45.0).abs());
        return match origin_tier {
            0 => Score {
                misses: 0,
                origin: 0,
                confirm_misses: 0,
                precise_misses: 0,
                cost,
                err: 0.0,
            },
            1 => Score {
                misses: 0,
                origin: 1,
                confirm_misses: 0,
                precise_misses: 0,
                cost: f64::MAX,
                err: dist,
            },
            _ => Score {
                misses: 0,
                origin: 2,
                confirm_misses: 0,
                precise_misses: 0,
                cost: f64::MAX,
                err: f64::MAX,
            },
        };
    }
    let cost = if energy { val.mean_e } else { val.mean_t };
    Score {
        misses: val.flights - val.within_1_5deg,
        origin: origin_tier,
        confirm_misses: confirm.map_or(0, |c| c.flights - c.within_1_5deg),
        precise_misses: if sel.precise {
            val.flights - val.within_0_01_0_5deg
        } else {
            0
        },
        cost: if cost.is_finite() { cost } else { f64::MAX },
        err: val.mean_err,
    }
}

/// Flies the policy in `bytes` from every start of `set` (in order, on this
/// thread: the result does not depend on any thread count). A flight whose
/// state the controller refuses is `None` (it counts as not landed).
///
/// # Errors
/// A policy that cannot be flown at all.
pub fn fly_set(
    bytes: &[u8],
    set: &[ValidationStart],
    precision: Precision,
) -> Result<Vec<Option<Flight>>, EvalError> {
    set.iter()
        .map(|v| match fly_from(bytes, &v.state, v.xi, precision) {
            Ok(f) => Ok(Some(f)),
            Err(EvalError::State { .. }) => Ok(None),
            Err(e) => Err(e),
        })
        .collect()
}

/// Flies `pilot` (the controller's torque of a state, e.g.
/// [`crate::common::evaluate::ActorNet::torque`]) with metadata `md` from
/// every start of `set`, as [`fly_set`] flies a policy file.
///
/// # Errors
/// A flight that cannot be flown at all.
pub fn fly_set_with(
    pilot: &mut dyn FnMut(&State<f32>) -> Result<f32, policy_runtime::StateError>,
    md: &policy_runtime::Metadata,
    set: &[ValidationStart],
    precision: Precision,
) -> Result<Vec<Option<Flight>>, EvalError> {
    set.iter()
        .map(
            |v| match fly_with_from(pilot, md, &v.state, v.xi, precision) {
                Ok(f) => Ok(Some(f)),
                Err(EvalError::State { .. }) => Ok(None),
                Err(e) => Err(e),
            },
        )
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flight(outcome: &str, x_t: f64, theta_t_deg: f64, t: f64, e: f64) -> Flight {
        Flight {
            outcome: outcome.into(),
            x_t,
            theta_t_deg,
            t,
            e,
            steps: 0,
            precision: Precision::F64,
            x0: 0.0,
            theta0: 0.0,
            rows: Vec::new(),
        }
    }

    #[test]
    fn a_skipped_validation_never_hides_a_better_network() {
        let good = flight("landed", 100.05, 45.5, 120.0, 3.0);
        let near = flight("landed", 100.3, 45.0, 100.0, 0.5);
        let oob = flight("out_of_bounds", 200.1, 0.0, 90.0, 1.0);
        let perfect = ValidationSummary::of(&vec![Some(good.clone()); 4]);
        let short = flight("landed", 98.0, 45.0, 110.0, 1.0);
        let one_miss = ValidationSummary::of(&[Some(good.clone()), Some(short)]);
        let best = score(&good, &perfect, false);
        assert!(best_leaves_origin_only(Some(&best)));
        assert!(!best_leaves_origin_only(None));
        assert!(!best_leaves_origin_only(Some(&score(
            &near, &perfect, false
        ))));
        assert!(!best_leaves_origin_only(Some(&score(
            &good, &one_miss, false
        ))));
        for origin in [&near, &oob] {
            assert!(!validation_can_matter(
                Some(&best),
                origin,
                Selection::default()
            ));
            // Whatever its validation flights would have given, and with
            // either cost (a faster or cheaper validation set included).
            let fast = flight("landed", 100.0, 45.0, 90.0, 0.1);
            let fast_set = ValidationSummary::of(&vec![Some(fast); 4]);
            for val in [&perfect, &one_miss, &fast_set, &ValidationSummary::of(&[])] {
                for energy in [false, true] {
                    let b = score(&good, &perfect, energy);
                    assert!(score(origin, val, energy) > b, "{origin:?} {val:?}");
                }
            }
        }
        assert!(validation_can_matter(
            Some(&best),
            &good,
            Selection::default()
        ));
        assert!(validation_can_matter(None, &near, Selection::default()));
    }

    #[test]
    fn select_precise_ranks_the_papers_precision_before_the_cost() {
        // Within 0.1 and 1° but not 0.01 and 0.5°, faster; and precise, slower.
        let loose = flight("landed", 100.05, 45.6, 115.0, 3.0);
        let precise = flight("landed", 100.004, 45.3, 116.0, 3.5);
        let set = |f: &Flight, n: usize| {
            let mut v = vec![Some(f.clone()); n];
            v.extend(vec![Some(loose.clone()); 4 - n]);
            ValidationSummary::of(&v)
        };
        assert_eq!(set(&precise, 3).within_0_01_0_5deg, 3);
        assert_eq!(set(&precise, 0).within_0_01_0_5deg, 0);
        let sel = |precise| Selection {
            precise,
            origin_precise: false,
        };
        let sc = |val: &ValidationSummary, p| score_selected(&precise, val, None, false, sel(p));
        // Without the flag the cost decides (precise_misses stays 0) …
        assert!(sc(&set(&precise, 0), false) < sc(&set(&precise, 4), false));
        assert_eq!(sc(&set(&precise, 0), false).precise_misses, 0);
        // … with it, more flights at the paper's precision win, then the cost.
        assert!(sc(&set(&precise, 4), true) < sc(&set(&precise, 3), true));
        assert!(sc(&set(&precise, 3), true) < sc(&set(&precise, 0), true));
        assert_eq!(sc(&set(&precise, 3), true).precise_misses, 1);
        // The tolerance 1 and 5° and the origin flight still come first.
        let short = flight("landed", 98.0, 45.0, 100.0, 1.0);
        let mut with_miss = vec![Some(precise.clone()); 3];
        with_miss.push(Some(short));
        let with_miss = ValidationSummary::of(&with_miss);
        assert!(sc(&set(&precise, 0), true) < sc(&with_miss, true));
        let off = flight("landed", 100.3, 45.0, 110.0, 1.0);
        let s_off = score_selected(&off, &set(&precise, 4), None, false, sel(true));
        assert!(sc(&set(&precise, 0), true) < s_off);
        assert!(best_leaves_origin_only(Some(&sc(&set(&precise, 0), true))));
    }

    #[test]
    fn select_origin_precise_asks_the_origin_flight_for_the_papers_precision() {
        let sel = Selection {
            precise: false,
            origin_precise: true,
        };
        let good = flight("landed", 100.004, 45.3, 116.0, 3.0);
        let perfect = ValidationSummary::of(&vec![Some(good.clone()); 4]);
        // Within 0.1 and 1° from the origin, faster: the default keeps it,
        // the flag the origin flight at the paper's precision.
        let loose = flight("landed", 100.05, 45.6, 115.0, 3.0);
        let fast_set = ValidationSummary::of(&vec![Some(loose.clone()); 4]);
        assert!(score(&loose, &fast_set, false) < score(&good, &perfect, false));
        let (s_good, s_loose) = (
            score_selected(&good, &perfect, None, false, sel),
            score_selected(&loose, &fast_set, None, false, sel),
        );
        assert_eq!((s_good.origin, s_loose.origin), (0, 1));
        assert!(s_good < s_loose);
        // Between two precise origin flights the validation mean decides,
        // not the origin's own T.
        let slow_origin = flight("landed", 99.995, 44.8, 116.5, 3.0);
        let fast_val =
            ValidationSummary::of(&vec![Some(flight("landed", 100.004, 45.3, 114.0, 3.0)); 4]);
        assert!(score_selected(&slow_origin, &fast_val, None, false, sel) < s_good);
        // Once the best is precise from the origin, a loose origin flight
        // cannot replace it, whatever its validation flights.
        assert!(best_leaves_origin_only(Some(&s_good)));
        assert!(!validation_can_matter(Some(&s_good), &loose, sel));
        assert!(validation_can_matter(
            Some(&s_good),
            &loose,
            Selection::default()
        ));
        assert!(validation_can_matter(Some(&s_good), &slow_origin, sel));
    }

    #[test]
    fn origin_only_ranking_is_the_old_one() {
        let none = ValidationSummary::of(&[]);
        let s = |f: &Flight, e| score(f, &none, e);
        let at_figure = flight("landed", 100.05, 45.5, 130.0, 9.0);
        let faster = flight("landed", 99.95, 44.5, 125.0, 12.0);
        let wrong_angle = flight("landed", 100.001, 103.0, 110.0, 2.0);
        let near = flight("landed", 100.3, 46.0, 140.0, 2.0);
        let oob = flight("out_of_bounds", 200.1, 0.0, 90.0, 1.0);
        assert!(s(&faster, false) < s(&at_figure, false));
        assert!(s(&at_figure, true) < s(&faster, true));
        assert!(s(&at_figure, false) < s(&wrong_angle, false));
        let n = s(&near, false);
        assert!(n.origin == 1 && (n.err - 3.0).abs() < 1e-9, "{n:?}");
        assert!(s(&near, false) < s(&wrong_angle, false));
        assert!(s(&wrong_angle, true) < s(&oob, true));
    }

    #[test]
    fn validation_count_comes_first_then_the_origin_then_the_cost() {
        let good = flight("landed", 100.05, 45.5, 120.0, 3.0);
        let slow = flight("landed", 100.05, 45.5, 130.0, 1.0);
        let off = flight("landed", 100.5, 80.0, 100.0, 1.0);
        let oob = flight("out_of_bounds", 200.1, 0.0, 90.0, 1.0);
        let all = |f: &Flight| ValidationSummary::of(&vec![Some(f.clone()); 4]);
        let mixed = ValidationSummary::of(&[
            Some(good.clone()),
            Some(good.clone()),
            Some(off.clone()),
            None,
        ]);
        assert_eq!(
            (mixed.landed, mixed.within_1, mixed.within_1_5deg),
            (3, 3, 2)
        );
        assert!((mixed.mean_t - 120.0).abs() < 1e-12);
        // (0.1 + 0.1 + 7 + 1000) / 4: θ 0.5° off is 0.1, 35° off is 7.
        assert!(
            (mixed.mean_err - 1007.2 / 4.0).abs() < 1e-9,
            "{}",
            mixed.mean_err
        );
        // Every validation flight within 1 and 5° beats a better origin.
        assert!(score(&off, &all(&good), false) < score(&good, &mixed, false));
        // Same count: the origin flight within 0.1 and 1° first …
        assert!(score(&good, &all(&slow), false) < score(&off, &all(&good), false));
        // … then T (time) or E (energy) of the validation flights.
        assert!(score(&good, &all(&good), false) < score(&good, &all(&slow), false));
        assert!(score(&good, &all(&slow), true) < score(&good, &all(&good), true));
        // No validation flight within: cost is the largest finite number.
        let s = score(&good, &all(&oob), false);
        assert_eq!((s.misses, s.cost, s.err), (4, f64::MAX, MISS_ERROR));
        let back: Score = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
    }
}
