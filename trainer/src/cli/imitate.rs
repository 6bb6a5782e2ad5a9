//! `glider imitate`: behaviour cloning from `glider oc` solutions
//! ([`trainer::imitate`]), the policy file and its report.
use anyhow::{bail, Context, Result};
use clap::Args;
use glider_core::Objective;
use indicatif::{ProgressBar, ProgressStyle};
use policy_runtime::{Metadata, PolicySpec};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use trainer::algos::racer::Racer;
use trainer::algos::{config_from_table, take_algo};
use trainer::common::evaluate::{encode_spec, Actor, ActorNet};
use trainer::common::run::eval::fly_evaluation;
use trainer::common::validation::{validation_set, ValidationSummary};
use trainer::common::AlgoConfig;
use trainer::flight::eval::Precision;
use trainer::fsio::{check_output, write_output, wrote};
use trainer::imitate::{fit, load_demo, Demo, ImitateConfig, ReplayCheck};
use trainer::test_set::{test_figures, TestReport};

/// Clone `glider oc` solutions into a policy: each solution's torque
/// schedule is replayed through the training simulation and its
/// observation–action pairs fitted by least squares. The policy file can
/// be flown, evaluated, or fine-tuned with `glider train --init-policy`.
#[derive(Debug, Args)]
pub struct ImitateArgs {
    /// `glider oc` output directories (summary.json, torques.txt), or
    /// directories whose subdirectories are (those with a summary.json are
    /// taken, in name order).
    #[arg(long, required = true, num_args = 1..)]
    pub demos: Vec<PathBuf>,
    /// A training config TOML (Racer's fields): the task, body, substeps,
    /// hidden layers and seed of the policy [default: Racer's defaults].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Time- or energy-optimal [config default: time].
    #[arg(long, value_parser = trainer::common::parse_objective)]
    pub objective: Option<Objective>,
    /// Passes over the demonstrations' steps.
    #[arg(long, default_value_t = ImitateConfig::default().epochs, value_parser = clap::value_parser!(usize))]
    pub epochs: usize,
    /// Steps per gradient step.
    #[arg(long, default_value_t = ImitateConfig::default().batch_size)]
    pub batch_size: usize,
    /// Adam step size (decayed to a tenth over the epochs).
    #[arg(long, default_value_t = ImitateConfig::default().learning_rate)]
    pub lr: f32,
    /// Seed of the initial weights and the batches [default: the config's].
    #[arg(long, value_parser = super::whole_number)]
    pub seed: Option<u64>,
    /// Policy file to write, and its report NAME.json beside it (refused if
    /// either exists, unless --force).
    #[arg(long)]
    pub out: PathBuf,
}

/// The report written beside the policy file.
#[derive(Serialize)]
struct Report<'a> {
    policy: String,
    settings: &'a ImitateConfig,
    hidden: &'a [usize],
    demos: Vec<&'a ReplayCheck>,
    steps: usize,
    grad_steps: u64,
    loss_first_epoch: f64,
    loss_final: f64,
    wall_s: f64,
    /// The origin flight, as `glider train`'s report names it.
    eval_f64: &'a trainer::flight::eval::Flight,
    validation: ValidationSummary,
    test: TestReport,
}

/// The demonstration directories `paths` name (each, or its subdirectories
/// holding a summary.json).
fn demo_dirs(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut dirs = Vec::new();
    for p in paths {
        if !p.is_dir() {
            bail!("--demos {}: not a directory", p.display());
        }
        if p.join("summary.json").exists() {
            dirs.push(p.clone());
            continue;
        }
        let mut subs: Vec<PathBuf> = std::fs::read_dir(p)
            .with_context(|| format!("--demos {}", p.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|d| d.join("summary.json").is_file())
            .collect();
        if subs.is_empty() {
            bail!(
                "--demos {}: neither a glider oc solution (summary.json) nor a directory of them",
                p.display()
            );
        }
        subs.sort();
        dirs.extend(subs);
    }
    Ok(dirs)
}

/// Runs `glider imitate`.
pub fn run(a: ImitateArgs) -> Result<()> {
    let report_path = a.out.with_extension("json");
    check_output(&a.out)?;
    check_output(&report_path)?;
    let (mut table, path) = super::read_config_table(a.config.as_deref())?;
    take_algo(&mut table, &path)?;
    let mut cfg = config_from_table::<Racer>(table, &path)?;
    if let Some(o) = a.objective {
        cfg.shared_mut().objective = o;
    }
    let settings = ImitateConfig {
        epochs: a.epochs,
        batch_size: a.batch_size,
        learning_rate: a.lr,
        seed: a.seed.unwrap_or(cfg.shared().seed),
        ..ImitateConfig::default()
    };
    let dirs = demo_dirs(&a.demos)?;
    let started = std::time::Instant::now();
    let demos: Vec<Demo> = dirs
        .iter()
        .map(|d| load_demo(&cfg, d))
        .collect::<Result<_, _>>()?;
    let mut err = std::io::stderr();
    for d in &demos {
        let r = &d.replay;
        writeln!(
            err,
            "demo {}: x0 {:.3} theta0 {:.3}: oc T {:.3} E {:.4} ({} turns); replay {} x_T {:.4} theta_T {:.2} deg T {:.3} E {:.4}, {} steps",
            r.dir, r.x0, r.theta0, r.oc_t, r.oc_e, r.turns, r.outcome, r.x_t, r.theta_t_deg, r.t, r.e, r.steps
        )?;
    }
    let steps: usize = demos.iter().map(|d| d.obs.len()).sum();
    let hidden = cfg.shared().hidden.clone();
    let bar = ProgressBar::new(settings.epochs as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "imitate {bar:30} epoch {pos}/{len} {msg} [{elapsed_precise}]",
        )
        .expect("a valid template"),
    );
    let fitted = fit(&demos, &hidden, &settings, |_, loss| {
        bar.inc(1);
        bar.set_message(format!("mse {loss:.3e}"));
    })?;
    bar.finish_and_clear();
    let actor = Actor {
        norm: &fitted.norm,
        net: &fitted.net,
        row: 0,
    };
    let s = cfg.shared();
    let md = Metadata {
        beta: s.body_beta,
        rho: s.body_rho,
        objective: s.objective,
        dt: s.task().dt,
        substeps: s.substeps,
        seed: settings.seed,
        training_steps: fitted.grad_steps,
        eval: None,
    };
    let net = ActorNet::new(&actor)?;
    let (origin, validation) =
        fly_evaluation(&net, &md, Precision::F64, &validation_set(&cfg), None)?;
    let name = a
        .out
        .file_stem()
        .map(|x| x.to_string_lossy().into_owned())
        .unwrap_or_else(|| "imitate".into());
    let spec = PolicySpec {
        arch: actor.arch()?,
        mean: fitted.norm.mean.to_vec(),
        scale: fitted.norm.scale.to_vec(),
        weights: actor.weights(),
        metadata: Metadata {
            eval: Some(origin.evaluation()),
            ..md
        },
        name: name.chars().take(policy_runtime::MAX_NAME_LEN).collect(),
    };
    let bytes = encode_spec(&spec)?;
    let test = test_figures(bytes.as_bytes())?;
    let report = Report {
        policy: a.out.display().to_string(),
        settings: &settings,
        hidden: &hidden,
        demos: demos.iter().map(|d| &d.replay).collect(),
        steps,
        grad_steps: fitted.grad_steps,
        loss_first_epoch: fitted.loss[0],
        loss_final: *fitted.loss.last().unwrap_or(&f64::NAN),
        wall_s: started.elapsed().as_secs_f64(),
        eval_f64: &origin,
        validation,
        test,
    };
    write_output(&a.out, bytes.as_bytes())?;
    wrote(&a.out);
    write_output(
        &report_path,
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    wrote(&report_path);
    writeln!(
        std::io::stdout(),
        "imitate: {} demos, {steps} steps, mse {:.3e} -> {:.3e}; origin: {} x_T {:.4} theta_T {:.2} deg T {:.3} E {:.4}; validation {}/{} within 0.1 and 1 deg, {} within 1 and 5 deg, mean E {:.4}; test set {:.1} % within 1 and 5 deg",
        demos.len(),
        report.loss_first_epoch,
        report.loss_final,
        origin.outcome,
        origin.x_t,
        origin.theta_t_deg,
        origin.t,
        origin.e,
        validation.within_0_1_1deg,
        validation.flights,
        validation.within_1_5deg,
        validation.mean_e,
        100.0 * report.test.summary.both_1_and_5deg
    )?;
    Ok(())
}
