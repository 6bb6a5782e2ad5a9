//! `glider robustness`: many flights of a policy from unseen starts and on
//! perturbed models (paper Fig. 4), summarised and drawn.
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use trainer::flight::eval::{read_policy, Precision};
use trainer::robustness::sensors::{Feed, SensorCondition, SensorSpec};
use trainer::robustness::{
    estimation_figures, figures, paper_starts, report, run, traces, Condition, StartSet, Study,
    StudyResult,
};

/// Fly a policy many times from unseen starts and with the model's
/// parameters Ψ perturbed by log-normal noise; write flights.csv,
/// summary.{json,md} and figures to --out.
#[derive(Debug, Args)]
pub struct RobustnessArgs {
    /// The policy file.
    #[arg(long)]
    pub policy: PathBuf,
    /// σ values of the proportional log-normal noise on Ψ = {A, B, μ, ν,
    /// C_T, C_R} (mean 1), one condition each; 0 is the nominal model.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0,0.1,0.2,0.4",
        allow_negative_numbers = true
    )]
    pub sigma: Vec<f64>,
    /// Flights per condition.
    #[arg(long, default_value_t = 10_000)]
    pub flights: u64,
    /// Starts: `origin` (rest at the origin), `paper` (rest at x0 = −40 …
    /// 40 in steps of 5), `train` (the training start distribution, drawn
    /// with --seed), or a CSV file with columns x,y,theta,u,v,w.
    #[arg(long, default_value = "origin")]
    pub starts: String,
    /// Seed of every random draw (noise, starts); keep it apart from the
    /// training seeds.
    #[arg(long, default_value_t = 1_000_003)]
    pub seed: u64,
    /// Worker threads (default: all cores). The flights do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Precision of the simulated body (the policy is always f32).
    #[arg(long, value_enum, default_value_t = Precision::F64)]
    pub precision: Precision,
    /// Sensor noise: Gaussian noise on each observation feature, as a
    /// fraction of its standardisation scale; one condition per value (σ = 0).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub obs_noise: Vec<f64>,
    /// Actuator delay in control intervals; one condition per value (σ = 0).
    #[arg(long, value_delimiter = ',')]
    pub delay: Vec<u32>,
    /// Torque quantisation in bits (2^b levels over [−1, 1]); one condition
    /// per value (σ = 0).
    #[arg(long, value_delimiter = ',')]
    pub quantize: Vec<u32>,
    /// Fly from sensors: TOML files of sensor sets (`configs/sensors/`,
    /// fields in docs/sensors.md), comma-separated. Each file gives two
    /// conditions (σ = 0): the policy fed the raw readings
    /// (`sensors=NAME/raw`) and fed the state estimator
    /// (`sensors=NAME/ekf`); the estimation figures are written per file.
    #[arg(long, value_delimiter = ',')]
    pub sensors: Vec<PathBuf>,
    /// Also write each figure as PNG (same content and size, embedded font).
    #[arg(long)]
    pub png: bool,
    /// Output directory (created; must not exist or be empty).
    #[arg(long)]
    pub out: PathBuf,
}

/// The sensor conditions of `--sensors`, two per file (raw, then ekf).
fn sensor_conditions(a: &RobustnessArgs) -> Result<Vec<Condition>> {
    let base = Condition::model_noise(0.0);
    let mut out = Vec::new();
    for path in &a.sensors {
        let spec = SensorSpec::load(path).map_err(anyhow::Error::msg)?;
        let name = path
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sensors".into());
        for feed in [Feed::Raw, Feed::Estimator] {
            out.push(Condition {
                name: format!("sensors={name}/{}", feed.short()),
                sensors: Some(SensorCondition {
                    file: path.display().to_string(),
                    spec: spec.clone(),
                    feed,
                }),
                ..base.clone()
            });
        }
    }
    Ok(out)
}

fn conditions(a: &RobustnessArgs) -> Vec<Condition> {
    let mut c: Vec<Condition> = a.sigma.iter().map(|&s| Condition::model_noise(s)).collect();
    let base = Condition::model_noise(0.0);
    for &f in &a.obs_noise {
        c.push(Condition {
            name: format!("obs-noise={f}"),
            obs_noise: f,
            ..base.clone()
        });
    }
    for &d in &a.delay {
        c.push(Condition {
            name: format!("delay={d}"),
            delay: d,
            ..base.clone()
        });
    }
    for &b in &a.quantize {
        c.push(Condition {
            name: format!("quantize={b}"),
            quantize_bits: b,
            ..base.clone()
        });
    }
    c
}

fn starts(spec: &str) -> Result<StartSet> {
    Ok(match spec {
        "origin" => StartSet::Fixed(vec![glider_core::origin_start()]),
        "paper" => StartSet::Fixed(paper_starts()),
        "train" => StartSet::Train,
        file => StartSet::from_csv(Path::new(file))?,
    })
}

/// `--out` must not exist, be an empty directory, or (with `--force`) be
/// a directory whose contents the finished study replaces as a whole.
fn check_out(out: &Path) -> Result<()> {
    if out.exists() {
        if !out.is_dir() {
            bail!("--out {} exists and is not a directory", out.display());
        }
        let empty = std::fs::read_dir(out)
            .with_context(|| format!("cannot read {}", out.display()))?
            .next()
            .is_none();
        if !empty && !trainer::fsio::force() {
            return Err(trainer::fsio::OutputError::Exists {
                path: out.display().to_string(),
            }
            .into());
        }
    }
    Ok(())
}

/// Runs `glider robustness`.
///
/// # Errors
/// Bad arguments (before anything is written), an unreadable policy, I/O.
pub fn run_cli(a: RobustnessArgs) -> Result<()> {
    let mut all = conditions(&a);
    all.extend(sensor_conditions(&a)?);
    let study = Study {
        conditions: all,
        flights: a.flights,
        starts: starts(&a.starts)?,
        seed: a.seed,
        precision: a.precision,
    };
    study.check()?;
    if let Some(b) = a.quantize.iter().find(|&&b| !(1..=32).contains(&b)) {
        bail!("--quantize must be 1 to 32 bits (2^b torque levels), got {b}");
    }
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    check_out(&a.out)?;
    let bytes = read_policy(&a.policy)?;
    // Decode once before the directory is made, so a bad file leaves nothing.
    policy_runtime::PolicyView::from_bytes(bytes.as_bytes())
        .with_context(|| format!("policy file {}", a.policy.display()))?;
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the worker threads")?;
    let total = study.flights * study.conditions.len() as u64;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} flights ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t0 = Instant::now();
    let result: StudyResult = pool.install(|| run(bytes.as_bytes(), &study, &|| bar.inc(1)))?;
    let wall = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let estimation = pool.install(|| estimation_traces(bytes.as_bytes(), &study))?;

    let summary = report::Summary {
        policy: a.policy.display().to_string(),
        starts: a.starts.clone(),
        seed: a.seed,
        precision: match a.precision {
            Precision::F32 => "f32".into(),
            Precision::F64 => "f64".into(),
        },
        wall_s: wall,
        flights_per_s: total as f64 / wall.max(1e-9),
        threads,
        conditions: study
            .conditions
            .iter()
            .enumerate()
            .map(|(i, c)| report::summarise(i, c, &result.flights))
            .collect(),
    };
    write_all(&a.out, &study, &result, &summary, &estimation, a.png)?;
    let mut out = std::io::stdout();
    for c in &summary.conditions {
        writeln!(
            out,
            "{}: landed {:.1}%, |x_T-100| <= 1 {:.1}%, <= 0.1 {:.1}%, |theta_T-45| <= 5deg {:.1}%, both {:.1}%",
            c.condition.name,
            100.0 * c.landed,
            100.0 * c.x_within_1,
            100.0 * c.x_within_0_1,
            100.0 * c.theta_within_5deg,
            100.0 * c.both_1_and_5deg
        )?;
    }
    writeln!(
        out,
        "{total} flights in {wall:.1} s ({:.0} flights/s, {threads} threads); wrote {}",
        summary.flights_per_s,
        a.out.display()
    )?;
    Ok(())
}

/// Flights traced for the estimation figures of one sensor file.
struct EstimationTraces {
    name: String,
    /// One flight (the ekf condition's flight 0) with each feed: (raw, ekf).
    one_flight: [Vec<trainer::robustness::sensors::TraceRow>; 2],
    /// The first [`ENVELOPE_FLIGHTS`] flights with each feed, on the ekf
    /// condition's starts and noise.
    many: [(String, Vec<Vec<trainer::robustness::sensors::TraceRow>>); 2],
}

/// Flights per feed in the error-envelope figure.
const ENVELOPE_FLIGHTS: u64 = 200;

/// Traces the flights of the estimation figures: for each sensor file
/// (its raw and ekf conditions side by side), both feeds on the ekf
/// condition's random streams.
fn estimation_traces(bytes: &[u8], study: &Study) -> Result<Vec<EstimationTraces>> {
    let mut out = Vec::new();
    for (ci, c) in study.conditions.iter().enumerate() {
        let Some(sc) = &c.sensors else { continue };
        if sc.feed != Feed::Estimator || ci == 0 {
            continue;
        }
        let raw = &study.conditions[ci - 1];
        let name = c
            .name
            .trim_start_matches("sensors=")
            .trim_end_matches("/ekf")
            .to_string();
        let n = ENVELOPE_FLIGHTS.min(study.flights);
        let tr = |cond: &Condition| -> Result<Vec<Vec<_>>> {
            Ok(traces(bytes, study, cond, ci, n)?
                .into_iter()
                .map(|(_, t)| t)
                .collect())
        };
        let raw_t = tr(raw)?;
        let ekf_t = tr(c)?;
        out.push(EstimationTraces {
            name,
            one_flight: [raw_t[0].clone(), ekf_t[0].clone()],
            many: [("raw".into(), raw_t), ("ekf".into(), ekf_t)],
        });
    }
    Ok(out)
}

/// Writes every output into a temporary sibling directory, then renames it
/// into place: a failure leaves no partial `--out`.
fn write_all(
    out: &Path,
    study: &Study,
    result: &StudyResult,
    summary: &report::Summary,
    estimation: &[EstimationTraces],
    png: bool,
) -> Result<()> {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "robustness".into());
    let tmp = out.with_file_name(format!(".{name}.partial-{}", std::process::id()));
    let write = || -> Result<()> {
        std::fs::create_dir_all(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        let mut w = csv::Writer::from_writer(Vec::new());
        for f in &result.flights {
            w.serialize(f)?;
        }
        let flights = w
            .into_inner()
            .map_err(|e| anyhow::anyhow!("{}", e.error()))?;
        let put = |name: &str, bytes: &[u8]| {
            let p = tmp.join(name);
            trainer::fsio::write_atomic(&p, bytes)
                .with_context(|| format!("cannot write {}", p.display()))
        };
        put("flights.csv", &flights)?;
        put(
            "summary.json",
            (serde_json::to_string_pretty(summary)? + "\n").as_bytes(),
        )?;
        put("summary.md", report::markdown(summary).as_bytes())?;
        let nominal = result.nominal_paths.first().cloned().unwrap_or_default();
        let exts: &[&str] = if png { &["svg", "png"] } else { &["svg"] };
        for ext in exts {
            figures::envelopes_svg(
                &tmp.join(format!("envelopes.{ext}")),
                &study.conditions,
                &result.envelopes,
                &nominal,
                &format!("Envelopes of {} trajectories per condition", study.flights),
            )?;
            figures::starts_svg(
                &tmp.join(format!("starts.{ext}")),
                &result.nominal_paths,
                "Nominal flights from the starts",
            )?;
            figures::landings_svg(
                &tmp.join(format!("landings.{ext}")),
                &study.conditions,
                &result.flights,
                "Landings: x_T against θ_T",
            )?;
            for e in estimation {
                estimation_figures::one_flight(
                    &tmp.join(format!("estimate-vs-truth-{}.{ext}", e.name)),
                    &e.one_flight,
                    &format!("|estimate − truth| over one flight, sensors {}", e.name),
                )?;
                estimation_figures::error_envelopes(
                    &tmp.join(format!("error-envelopes-{}.{ext}", e.name)),
                    &e.many,
                    &format!(
                        "|estimate − truth|, median and 95th percentile of {} flights, sensors {}",
                        e.many.first().map_or(0, |f| f.1.len()),
                        e.name
                    ),
                )?;
            }
        }
        // An existing --out (empty, or replaced under --force) moves aside
        // first and is removed only once the new results are in place.
        let old = out.with_file_name(format!(".{name}.old-{}", std::process::id()));
        let moved = out.exists();
        if moved {
            std::fs::rename(out, &old)
                .with_context(|| format!("cannot replace {}", out.display()))?;
        }
        if let Err(e) = std::fs::rename(&tmp, out) {
            if moved {
                let _ = std::fs::rename(&old, out);
            }
            return Err(e).with_context(|| format!("cannot move the results to {}", out.display()));
        }
        if moved {
            let _ = std::fs::remove_dir_all(&old);
        }
        trainer::fsio::sync_dir(out);
        Ok(())
    };
    let r = write();
    if r.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    r
}
