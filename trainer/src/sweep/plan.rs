//! `DIR/plan.toml`: the grid, the per-cell budget and one numbered cell per
//! (objective, β, ρ*, seed), each a complete `glider train` invocation (run
//! from `DIR`) with its own run directory `DIR/cells/NAME/`.
use super::SweepError;
use crate::fsio::{read_text, write_atomic, MAX_CONFIG_BYTES};
use serde::{Deserialize, Serialize};
use std::path::{Component, Path};

/// The plan's file name inside the sweep directory.
pub const PLAN_FILE: &str = "plan.toml";
/// The config's copy inside the sweep directory (`--config`).
pub const CONFIG_FILE: &str = "config.toml";
/// The copy of the time-optimal cells' own config (`--time-config`).
pub const TIME_CONFIG_FILE: &str = "config-time.toml";
/// The copy of the energy-optimal cells' own config (`--energy-config`).
pub const ENERGY_CONFIG_FILE: &str = "config-energy.toml";
/// The copy of `glider sweep plan --init-policy` in the sweep directory.
pub const INIT_POLICY_FILE: &str = "init.policy";
/// The version of the plan format this build reads and writes.
pub const PLAN_VERSION: u32 = 1;
/// The paper's density ratios ρ* (section 4, Fig. 3).
pub const PAPER_RHO: [f64; 6] = [25.0, 50.0, 100.0, 200.0, 400.0, 800.0];
/// The paper's aspect ratios β (section 4, Fig. 3).
pub const PAPER_BETA: [f64; 5] = [0.025, 0.05, 0.1, 0.2, 0.4];
/// At most this many cells in one plan.
pub const MAX_CELLS: usize = 100_000;

/// The objective of a cell (the `--objective` of `glider train`): the task's
/// own type.
pub use glider_core::Objective;

/// Parses `time` or `energy` (a plan's `--objectives` list).
///
/// # Errors
/// [`SweepError::Invalid`] for anything else.
pub fn parse_objective(s: &str) -> Result<Objective, SweepError> {
    crate::common::parse_objective(s.trim())
        .map_err(|e| SweepError::Invalid(format!("unknown objective {:?} ({e})", s.trim())))
}

/// The grid of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// Objectives, outermost loop.
    pub objectives: Vec<Objective>,
    /// Aspect ratios β.
    pub beta: Vec<f64>,
    /// Density ratios ρ*.
    pub rho: Vec<f64>,
    /// Training seeds, innermost loop.
    pub seeds: Vec<u64>,
}

impl Grid {
    /// The paper's grid, both objectives, seed 1.
    pub fn paper() -> Self {
        Grid {
            objectives: vec![Objective::Time, Objective::Energy],
            beta: PAPER_BETA.to_vec(),
            rho: PAPER_RHO.to_vec(),
            seeds: vec![1],
        }
    }

    /// Checks that no axis is empty or repeats a value and that β and ρ*
    /// are finite and positive.
    ///
    /// # Errors
    /// [`SweepError::Invalid`] naming the axis.
    pub fn check(&self) -> Result<(), SweepError> {
        let bad = |m: String| Err(SweepError::Invalid(m));
        for (name, n) in [
            ("objectives", self.objectives.len()),
            ("beta", self.beta.len()),
            ("rho", self.rho.len()),
            ("seeds", self.seeds.len()),
        ] {
            if n == 0 {
                return bad(format!("empty grid: --{name} has no value"));
            }
        }
        for (name, v) in [("beta", &self.beta), ("rho", &self.rho)] {
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
                return bad(format!(
                    "--{name} values must be finite and positive, got {x}"
                ));
            }
            for (i, a) in v.iter().enumerate() {
                if v[..i].contains(a) {
                    return bad(format!("--{name} repeats {a}"));
                }
            }
        }
        for (i, a) in self.objectives.iter().enumerate() {
            if self.objectives[..i].contains(a) {
                return bad(format!("--objectives repeats {}", a.name()));
            }
        }
        for (i, a) in self.seeds.iter().enumerate() {
            if self.seeds[..i].contains(a) {
                return bad(format!("--seeds repeats {a}"));
            }
        }
        let n = self.objectives.len() * self.beta.len() * self.rho.len() * self.seeds.len();
        if n > MAX_CELLS {
            return bad(format!("the grid has {n} cells, more than {MAX_CELLS}"));
        }
        Ok(())
    }

    /// The number of cells.
    pub fn len(&self) -> usize {
        self.objectives.len() * self.beta.len() * self.rho.len() * self.seeds.len()
    }

    /// Whether the grid has no cell.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What every cell trains for.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budget {
    /// `--steps` of every cell (environment steps), if set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// `--minutes` of every cell (wall-clock, counted across resumes), if set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minutes: Option<f64>,
    /// The training config, relative to the sweep directory (a copy of
    /// `glider sweep plan --config`), if set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<String>,
    /// The time-optimal cells' config instead of `config`, relative to the
    /// sweep directory (a copy of `glider sweep plan --time-config`), if set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_config: Option<String>,
    /// The energy-optimal cells' config instead of `config` (a copy of
    /// `glider sweep plan --energy-config`), if set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub energy_config: Option<String>,
    /// Threads of every cell, if pinned at plan time (else chosen when a
    /// cell starts: cores / jobs locally, the CPUs of the Slurm task).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
    /// The policy file every cell starts from (`glider train
    /// --init-policy`), relative to the sweep directory (a copy of
    /// `glider sweep plan --init-policy`), if set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_policy: Option<String>,
}

impl Budget {
    /// The config file of the cells of `objective`: its own if set, else
    /// the common one.
    pub fn config_for(&self, objective: Objective) -> Option<&String> {
        match objective {
            Objective::Time => self.time_config.as_ref(),
            Objective::Energy => self.energy_config.as_ref(),
        }
        .or(self.config.as_ref())
    }
}

/// One cell: a complete `glider train` invocation, run from the sweep
/// directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cell {
    /// Its number, 0 … N − 1 (the Slurm array index).
    pub index: usize,
    /// `III-OBJECTIVE-bBETA-rRHO-sSEED`.
    pub name: String,
    /// Objective.
    pub objective: Objective,
    /// Aspect ratio β.
    pub beta: f64,
    /// Density ratio ρ*.
    pub rho: f64,
    /// Training seed.
    pub seed: u64,
    /// Its run directory, relative to the sweep directory: `cells/NAME`.
    pub run_dir: String,
    /// The policy file it exports, relative to the sweep directory.
    pub policy: String,
    /// The arguments of the `glider` executable (`train …`).
    pub args: Vec<String>,
}

/// The whole plan (`DIR/plan.toml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// [`PLAN_VERSION`].
    pub version: u32,
    /// The grid.
    pub grid: Grid,
    /// The per-cell budget.
    pub budget: Budget,
    /// The cells, in index order: objective, then β, then ρ*, then seed.
    pub cells: Vec<Cell>,
}

/// The value following `flag` in `args` (`--flag value` or `--flag=value`).
pub fn flag_value<'a>(args: &'a [String], flag: &str) -> Option<&'a str> {
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == flag {
            return it.next().map(String::as_str);
        }
        if let Some(v) = a.strip_prefix(flag).and_then(|r| r.strip_prefix('=')) {
            return Some(v);
        }
    }
    None
}

/// A relative path of plain components (no `..`, not absolute).
fn plain_relative(p: &str) -> bool {
    !p.is_empty()
        && Path::new(p)
            .components()
            .all(|c| matches!(c, Component::Normal(_)))
}

impl Plan {
    /// The plan of `grid` with `budget`: cell args `train --objective O
    /// --beta B --rho R --seed S --keep-best --run-dir cells/NAME --out
    /// cells/NAME/NAME.policy [--steps N] [--minutes M] [--config C]`,
    /// C the objective's config ([`Budget::config_for`]).
    ///
    /// # Errors
    /// A grid or budget that fails [`Plan::check`].
    pub fn new(grid: Grid, budget: Budget) -> Result<Self, SweepError> {
        grid.check()?;
        let mut cells = Vec::with_capacity(grid.len());
        for &objective in &grid.objectives {
            for &beta in &grid.beta {
                for &rho in &grid.rho {
                    for &seed in &grid.seeds {
                        let index = cells.len();
                        let name =
                            format!("{index:03}-{}-b{beta}-r{rho}-s{seed}", objective.name());
                        let run_dir = format!("cells/{name}");
                        let policy = format!("{run_dir}/{name}.policy");
                        let mut args: Vec<String> = [
                            "train",
                            "--objective",
                            objective.name(),
                            "--beta",
                            &beta.to_string(),
                            "--rho",
                            &rho.to_string(),
                            "--seed",
                            &seed.to_string(),
                            "--keep-best",
                            "--run-dir",
                            &run_dir,
                            "--out",
                            &policy,
                        ]
                        .iter()
                        .map(|s| s.to_string())
                        .collect();
                        if let Some(s) = budget.steps {
                            args.extend(["--steps".into(), s.to_string()]);
                        }
                        if let Some(m) = budget.minutes {
                            args.extend(["--minutes".into(), m.to_string()]);
                        }
                        if let Some(c) = budget.config_for(objective) {
                            args.extend(["--config".into(), c.clone()]);
                        }
                        if let Some(p) = &budget.init_policy {
                            args.extend(["--init-policy".into(), p.clone()]);
                        }
                        cells.push(Cell {
                            index,
                            name,
                            objective,
                            beta,
                            rho,
                            seed,
                            run_dir,
                            policy,
                            args,
                        });
                    }
                }
            }
        }
        let plan = Plan {
            version: PLAN_VERSION,
            grid,
            budget,
            cells,
        };
        plan.check()?;
        Ok(plan)
    }

    /// Checks everything a hand-edited plan could get wrong: the version,
    /// the grid and budget, and every cell (its index is its position,
    /// unique names of plain characters, run directory `cells/NAME`, a
    /// policy inside it, `train` arguments that name the cell's objective,
    /// β, ρ*, seed, run directory and policy, no `--resume`).
    ///
    /// # Errors
    /// [`SweepError::Invalid`] naming the first problem.
    pub fn check(&self) -> Result<(), SweepError> {
        let bad = |m: String| Err(SweepError::Invalid(m));
        if self.version != PLAN_VERSION {
            return bad(format!(
                "plan version {} is not {PLAN_VERSION} (written by another glider version?)",
                self.version
            ));
        }
        self.grid.check()?;
        if self.budget.steps == Some(0) {
            return bad("budget steps must be at least 1".into());
        }
        if let Some(m) = self.budget.minutes {
            if !(m.is_finite() && m > 0.0) {
                return bad(format!(
                    "budget minutes must be finite and positive, got {m}"
                ));
            }
        }
        if self.budget.threads == Some(0) {
            return bad("budget threads must be at least 1".into());
        }
        for (what, c) in [
            ("config", &self.budget.config),
            ("time_config", &self.budget.time_config),
            ("energy_config", &self.budget.energy_config),
            ("init_policy", &self.budget.init_policy),
        ] {
            if let Some(c) = c {
                if !plain_relative(c) {
                    return bad(format!(
                        "budget {what} {c:?} must be a relative path inside the sweep directory"
                    ));
                }
            }
        }
        if self.cells.is_empty() {
            return bad("the plan has no cell".into());
        }
        if self.cells.len() > MAX_CELLS {
            return bad(format!("the plan has more than {MAX_CELLS} cells"));
        }
        for (i, c) in self.cells.iter().enumerate() {
            let cbad = |m: String| bad(format!("cell {i}: {m}"));
            if c.index != i {
                return cbad(format!("index {} is not its position {i}", c.index));
            }
            if c.name.is_empty()
                || !c
                    .name
                    .chars()
                    .all(|ch| ch.is_ascii_alphanumeric() || "._-".contains(ch))
                || c.name.starts_with('.')
            {
                return cbad(format!(
                    "name {:?} must be letters, digits, '.', '_', '-'",
                    c.name
                ));
            }
            if self.cells[..i].iter().any(|o| o.name == c.name) {
                return cbad(format!("name {:?} repeats", c.name));
            }
            if !(c.beta.is_finite() && c.beta > 0.0 && c.rho.is_finite() && c.rho > 0.0) {
                return cbad(format!(
                    "beta {} and rho {} must be finite and positive",
                    c.beta, c.rho
                ));
            }
            if c.run_dir != format!("cells/{}", c.name) {
                return cbad(format!(
                    "run_dir {:?} is not \"cells/{}\"",
                    c.run_dir, c.name
                ));
            }
            if !(plain_relative(&c.policy)
                && c.policy.starts_with(&format!("{}/", c.run_dir))
                && c.policy.ends_with(".policy"))
            {
                return cbad(format!(
                    "policy {:?} must be a .policy file inside {}",
                    c.policy, c.run_dir
                ));
            }
            if c.args.first().map(String::as_str) != Some("train") {
                return cbad("args must start with \"train\"".into());
            }
            if c.args.iter().any(|a| a.starts_with("--resume")) {
                return cbad("args must not contain --resume (a cell resumes by itself)".into());
            }
            let expect = [
                ("--objective", c.objective.name().to_string()),
                ("--run-dir", c.run_dir.clone()),
                ("--out", c.policy.clone()),
                ("--seed", c.seed.to_string()),
            ];
            for (flag, want) in expect {
                if flag_value(&c.args, flag) != Some(want.as_str()) {
                    return cbad(format!("args must contain {flag} {want}"));
                }
            }
            for (flag, want) in [("--beta", c.beta), ("--rho", c.rho)] {
                let got = flag_value(&c.args, flag).and_then(|v| v.parse::<f64>().ok());
                if got != Some(want) {
                    return cbad(format!("args must contain {flag} {want}"));
                }
            }
        }
        Ok(())
    }

    /// Reads and checks `DIR/plan.toml`.
    ///
    /// # Errors
    /// A missing or unreadable file, one that does not parse, or a plan
    /// that fails [`Plan::check`] (the message names the file).
    pub fn load(dir: &Path) -> Result<Self, SweepError> {
        let path = dir.join(PLAN_FILE);
        let text = read_text(&path, MAX_CONFIG_BYTES).map_err(|e| {
            SweepError::Invalid(format!(
                "{}: {e} (write one with `glider sweep plan --dir {}`)",
                path.display(),
                dir.display()
            ))
        })?;
        let plan: Plan = toml::from_str(&text).map_err(|e| {
            SweepError::Invalid(format!(
                "{} does not parse: {}",
                path.display(),
                e.message()
            ))
        })?;
        plan.check()
            .map_err(|e| SweepError::Invalid(format!("{}: {e}", path.display())))?;
        Ok(plan)
    }

    /// The plan as TOML.
    ///
    /// # Errors
    /// [`SweepError::Invalid`] if it cannot be serialised.
    pub fn to_toml(&self) -> Result<String, SweepError> {
        let body = toml::to_string(self).map_err(|e| SweepError::Invalid(e.to_string()))?;
        Ok(format!(
            "# glider sweep plan: one cell per (objective, beta, rho, seed); each cell's\n\
             # args are a complete `glider` invocation, run from this directory.\n{body}"
        ))
    }

    /// Writes the plan into `dir` (created, with `dir/cells/`), after the
    /// files `configs` (file name inside `dir`, contents: configs, the init
    /// policy), e.g.
    /// ([`CONFIG_FILE`], a config's text). A directory that already holds
    /// this very plan (and configs) is left as it is; one that holds
    /// another plan is refused.
    ///
    /// Returns whether anything was written.
    ///
    /// # Errors
    /// Another plan or config in `dir`, I/O.
    pub fn write(&self, dir: &Path, configs: &[(&str, &[u8])]) -> Result<bool, SweepError> {
        let text = self.to_toml()?;
        let path = dir.join(PLAN_FILE);
        let same = |p: &Path, want: &[u8]| std::fs::read(p).ok().as_deref() == Some(want);
        if path.exists() {
            let cfg_ok = configs.iter().all(|(f, c)| same(&dir.join(f), c));
            if same(&path, text.as_bytes()) && cfg_ok {
                return Ok(false);
            }
            return Err(SweepError::Invalid(format!(
                "{} holds another plan; choose another --dir or remove it",
                path.display()
            )));
        }
        for (f, c) in configs {
            let cfg_path = dir.join(f);
            if cfg_path.exists() && !same(&cfg_path, c) {
                return Err(SweepError::Invalid(format!(
                    "{} exists with other contents; choose another --dir or remove it",
                    cfg_path.display()
                )));
            }
        }
        let cells = dir.join("cells");
        std::fs::create_dir_all(&cells).map_err(|e| SweepError::io(&cells, e))?;
        for (f, c) in configs {
            let cfg_path = dir.join(f);
            write_atomic(&cfg_path, c).map_err(|e| SweepError::io(&cfg_path, e))?;
        }
        write_atomic(&path, text.as_bytes()).map_err(|e| SweepError::io(&path, e))?;
        Ok(true)
    }

    /// The cell at `index`.
    ///
    /// # Errors
    /// [`SweepError::Invalid`] if the index is out of range.
    pub fn cell(&self, index: usize) -> Result<&Cell, SweepError> {
        self.cells.get(index).ok_or_else(|| {
            SweepError::Invalid(format!(
                "cell index {index} is out of range: the plan has {} cells (0 … {})",
                self.cells.len(),
                self.cells.len() - 1
            ))
        })
    }
}

/// Parses a comma-separated list with `parse` (the values of `--flag`).
///
/// # Errors
/// [`SweepError::Invalid`]: an empty list ("empty grid") or a bad value.
pub fn parse_list<T>(
    flag: &str,
    s: &str,
    parse: impl Fn(&str) -> Result<T, SweepError>,
) -> Result<Vec<T>, SweepError> {
    if s.trim().is_empty() {
        return Err(SweepError::Invalid(format!(
            "empty grid: --{flag} has no value"
        )));
    }
    s.split(',')
        .map(|v| {
            let v = v.trim();
            if v.is_empty() {
                return Err(SweepError::Invalid(format!(
                    "--{flag} {s:?} has an empty value"
                )));
            }
            parse(v)
        })
        .collect()
}

/// Parses a number of a grid axis.
///
/// # Errors
/// [`SweepError::Invalid`] naming the flag.
pub fn parse_num<T: std::str::FromStr>(flag: &str, v: &str) -> Result<T, SweepError> {
    v.parse()
        .map_err(|_| SweepError::Invalid(format!("--{flag}: {v:?} is not a valid number")))
}
