//! The export at the end of a run: the policy file of the selected network
//! and its JSON report (`NAME.json`), and the digest by which a resume
//! recognises them ([`file_sha256`]).

use super::{actor_net, fly_evaluation, fly_summary, write_json, RunError, RunInfo, Trained};
use crate::common::evaluate::{actor_spec, encode_spec};
use crate::common::validation::{confirmation_set, ValidationStart, ValidationSummary};
use crate::common::Algorithm;
use crate::flight::eval::{Flight, Precision};
use crate::fsio::write_atomic;
use serde::Serialize;
use std::path::Path;

/// The JSON written beside the policy file.
#[derive(Serialize)]
struct Report<'a, C, T> {
    policy: String,
    algo: &'static str,
    config: &'a C,
    episodes: u64,
    env_steps: u64,
    grad_steps: u64,
    wall_s: f64,
    selected_episode: u64,
    eval_f64: &'a Flight,
    eval_f32: &'a Flight,
    /// The sensor set of a `--sensors` run, and the exported network's
    /// flight from the origin fed the filter's estimate from it (f64 body).
    #[serde(skip_serializing_if = "Option::is_none")]
    sensors: Option<&'a crate::common::sensors::SensorSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    eval_sensors: Option<Flight>,
    /// The exported network on the validation set (f64 body; from the
    /// sensors in a `--sensors` run).
    validation: ValidationSummary,
    /// The exported network on the confirmation set, if the run has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    confirmation: Option<ValidationSummary>,
    /// The exported network on the test set.
    test: &'a T,
    /// The policy file the run started from, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    init_policy: Option<&'a Path>,
}

/// Writes the policy file of the last network (or, with keep-best, of the
/// best evaluation's) and its JSON report.
pub(super) fn export<A: Algorithm, T: Serialize>(
    last: A,
    dir: &Path,
    info: &RunInfo,
    name: &str,
    vset: &[ValidationStart],
    test: impl FnOnce(&[u8]) -> Result<T, RunError>,
) -> Result<Trained<T>, RunError> {
    let (exported, selected) = match (&info.best, info.keep_best) {
        (Some(b), true) => (A::load(&dir.join("best.bin"))?, b.episode),
        _ => {
            let e = last.counters().episodes;
            (last, e)
        }
    };
    let (net, md) = actor_net(&exported)?;
    // The policy file records its flight from the true state; a run with
    // sensors also reports (and selected on) the flights from them.
    let sensors = info.sensors.as_ref();
    let (eval_f64, mut validation) = fly_evaluation(&net, &md, Precision::F64, vset, None)?;
    let eval_sensors = match sensors {
        Some(_) => {
            let (f, v) = fly_evaluation(&net, &md, Precision::F64, vset, sensors)?;
            validation = v;
            Some(f)
        }
        None => None,
    };
    let cset = confirmation_set(exported.config());
    let confirmation = if cset.is_empty() {
        None
    } else {
        Some(fly_summary(&net, &md, Precision::F64, &cset, sensors)?)
    };
    let (eval_f32, _) = fly_evaluation(&net, &md, Precision::F32, &[], None)?;
    let spec = actor_spec(&exported, name, Some(eval_f64.evaluation()))?;
    let bytes = encode_spec(&spec)?;
    let test = test(bytes.as_bytes())?;
    let write_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RunError::Write { path, source }
    };
    if let Some(parent) = info.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(write_err(parent))?;
    }
    // The outputs were checked when the run started or resumed.
    write_atomic(&info.out, bytes.as_bytes()).map_err(write_err(&info.out))?;
    let c = exported.counters();
    let report = Report {
        policy: info.out.display().to_string(),
        algo: A::NAME,
        config: exported.config(),
        episodes: c.episodes,
        env_steps: c.env_steps,
        grad_steps: c.grad_steps,
        wall_s: info.wall_s,
        selected_episode: selected,
        eval_f64: &eval_f64,
        eval_f32: &eval_f32,
        sensors,
        eval_sensors,
        validation,
        confirmation,
        test: &test,
        init_policy: info.init_policy.as_deref(),
    };
    let report_sha256 = write_json(&info.out.with_extension("json"), &report)?;
    Ok(Trained {
        policy_sha256: file_sha256(bytes.as_bytes()),
        report_sha256,
        out: info.out.clone(),
        eval_f64,
        eval_f32,
        selected_episode: selected,
        env_steps: c.env_steps,
        validation,
        test,
        wall_s: info.wall_s,
    })
}

/// SHA-256 of `bytes` as 64 lower-case hexadecimal digits: how a run
/// recognises the policy file it exported ([`RunInfo::exported_sha256`]).
pub fn file_sha256(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}
