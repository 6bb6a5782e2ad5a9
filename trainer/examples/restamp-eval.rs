//! Re-evaluates a committed policy file with the controller definition of
//! this version (`glider eval` at f64 from rest at the origin) and rewrites
//! its stored evaluation (metadata field 14); the weights and everything
//! else stay as they are. Prints the old and the new record.
//!
//! `cargo run --release -p trainer --example restamp-eval -- policies/time-b0.1-r200.policy`
use anyhow::{Context, Result};
use policy_runtime::{encode, PolicySpec, PolicyView};
use trainer::flight::eval::{fly, read_policy, Precision};

fn main() -> Result<()> {
    for path in std::env::args().skip(1) {
        let bytes = read_policy(path.as_ref())?;
        let view = PolicyView::from_bytes(bytes.as_bytes()).context("policy file")?;
        let flight = fly(bytes.as_bytes(), 0.0, 0.0, Precision::F64)?;
        let mut spec = PolicySpec::from_view(&view);
        println!("{path}: stored {:?}", spec.metadata.eval);
        spec.metadata.eval = Some(flight.evaluation());
        println!("{path}: new    {:?}", spec.metadata.eval);
        std::fs::write(&path, encode(&spec)?).with_context(|| format!("writing {path}"))?;
    }
    Ok(())
}
