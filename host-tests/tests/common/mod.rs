//! Helpers shared by the closed-loop and export-chain tests.

use host_tests::{TEST_MEAN, TEST_SCALE};
use trainer::algos::racer::{Config, Racer};
use trainer::common::standardize::Standardizer;
use trainer::common::Algorithm;
use trainer::common::Shared;

/// A trainer network of hidden widths `hidden` with the seeded initial
/// weights of `Racer::new` (output layer at full scale, so the policy
/// steers) and the test standardisation, ready for the trainer's export.
pub fn seeded_racer(hidden: &[usize], seed: u64) -> Racer {
    let mut racer = Racer::new(Config {
        shared: Shared {
            hidden: hidden.to_vec(),
            seed,
            ..Shared::default()
        },
        output_init_scale: 1.0,
        ..Config::default()
    })
    .expect("config");
    racer.norm = Some(Standardizer {
        mean: TEST_MEAN,
        scale: TEST_SCALE,
    });
    racer
}
