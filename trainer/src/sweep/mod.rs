//! The paper's (ρ*, β) study (section 4, Fig. 3) as a sweep of training
//! runs: a plan of numbered cells, each a complete `glider train`
//! invocation with its own run directory ([`plan`]), one cell run or
//! resumed by spawning the `glider` executable ([`cell`]), every unfinished
//! cell on this machine ([`run`]) or as a Slurm job array ([`slurm`]), and
//! the flights, flight patterns and Fig. 3 of the finished cells
//! ([`collect`], [`pattern`], [`phase`], written by [`report`]).
//!
//! The sweep talks to the trainer only through the `glider train` command
//! line and the files a run leaves (its run directory, the policy file and
//! the JSON beside it), so it does not depend on the trainer's internals.

pub mod cell;
pub mod collect;
pub mod fallback;
pub mod oc;
pub mod oc_map;
pub mod pattern;
pub mod phase;
pub mod plan;
pub mod report;
pub mod run;
pub mod slurm;

/// Why a sweep command failed.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Bad arguments or a plan that does not make sense.
    #[error("{0}")]
    Invalid(String),
    /// A file or directory could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A cell's training run failed.
    #[error("cell {index} ({name}): {why}")]
    Cell {
        /// The cell's index.
        index: usize,
        /// The cell's name.
        name: String,
        /// What happened.
        why: String,
    },
}

impl SweepError {
    /// An I/O error on `path`.
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        SweepError::Io {
            path: path.display().to_string(),
            source,
        }
    }
}
