//! The run directory's CSV logs as typed rows, one definition for the
//! writer (the training loop, [`Log`]) and the readers (`glider study`,
//! `glider plot`): `episodes.csv`, one row per training episode, and
//! `evals.csv`, one row per deterministic evaluation from the origin.
//!
//! Numbers are written with Rust's shortest round-trip formatting (`{}`),
//! `wall_s` with one decimal; the header is the rows' field names.

pub use crate::common::checkpoint::LogMark;
use crate::fsio::{read_text, write_atomic, InputError, MAX_CSV_BYTES};
use serde::{de::DeserializeOwned, Deserialize, Serialize, Serializer};
use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Why a log cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// Writing or syncing the file.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A row that does not serialise or parse.
    #[error("{path}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: csv::Error,
    },
    /// A file that does not start with the rows' header.
    #[error("{path} does not start with the header {header:?}")]
    Header {
        /// The file.
        path: PathBuf,
        /// The expected header.
        header: String,
    },
    /// A log that is not what the run's checkpoint recorded: resuming it
    /// would lose or mix rows, so the resume is refused.
    #[error(
        "{path} does not match the run's checkpoint: {what}; the run cannot be resumed with it \
         (restore the log, or start a fresh run)"
    )]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// What differs.
        what: String,
    },
    /// A log kept only compressed (`episodes.csv.gz`, as in `results/`):
    /// readers take it as it is, but a resumed run appends to the plain
    /// file, so the resume is refused until it is decompressed.
    #[error(
        "{path} is kept compressed ({path}.gz): decompress it (gunzip -k {path}.gz) to resume \
         the run"
    )]
    Compressed {
        /// The plain log the run would append to.
        path: PathBuf,
    },
    /// A file that is missing, not a regular file, or too large.
    #[error(transparent)]
    Input(#[from] InputError),
}

fn display<S: Serializer, T: std::fmt::Display>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

fn one_decimal<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{v:.1}"))
}

/// One row of `episodes.csv`: a stochastic training episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Episode number (1-based).
    pub episode: u64,
    /// Environment steps in total after it.
    pub env_steps: u64,
    /// Final x.
    #[serde(rename = "x_T", serialize_with = "display")]
    pub x_t: f64,
    /// Final θ, degrees in [0, 360).
    #[serde(rename = "theta_T", serialize_with = "display")]
    pub theta_t_deg: f64,
    /// Flight time.
    #[serde(rename = "T", serialize_with = "display")]
    pub t: f64,
    /// Control energy.
    #[serde(rename = "E", serialize_with = "display")]
    pub e: f64,
    /// Sum of the unscaled rewards.
    #[serde(rename = "return", serialize_with = "display")]
    pub ret: f64,
    /// `landed`, `out_of_bounds`, `time_limit`, `non_finite`.
    pub outcome: String,
}

impl EpisodeRow {
    /// The row of a training episode.
    pub fn of(s: &crate::common::EpisodeSummary) -> Self {
        Self {
            episode: s.episode,
            env_steps: s.env_steps,
            x_t: s.x_t,
            theta_t_deg: s.theta_t.to_degrees(),
            t: s.t,
            e: s.e,
            ret: s.ret,
            outcome: s.outcome.name().into(),
        }
    }

    /// Whether it landed.
    pub fn landed(&self) -> bool {
        self.outcome == glider_core::Outcome::Landed.name()
    }
}

/// One row of `evals.csv`: a deterministic flight from the origin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRow {
    /// Episode after which it was taken.
    pub episode: u64,
    /// Environment steps by then.
    pub env_steps: u64,
    /// Gradient steps by then.
    pub grad_steps: u64,
    /// Wall-clock seconds since the run started (across resumes).
    #[serde(serialize_with = "one_decimal")]
    pub wall_s: f64,
    /// `landed`, `out_of_bounds`, ...
    pub outcome: String,
    /// Final x.
    #[serde(rename = "x_T", serialize_with = "display")]
    pub x_t: f64,
    /// Final θ, degrees in [0, 360).
    #[serde(rename = "theta_T", serialize_with = "display")]
    pub theta_t_deg: f64,
    /// Landing time.
    #[serde(rename = "T", serialize_with = "display")]
    pub t: f64,
    /// Energy.
    #[serde(rename = "E", serialize_with = "display")]
    pub e: f64,
    /// Validation flights flown ([`crate::common::validation`]; 0 in logs from
    /// before the validation set).
    #[serde(default)]
    pub val_flights: u32,
    /// Validation flights landed.
    #[serde(default)]
    pub val_landed: u32,
    /// Validation flights within |x_T − 100| ≤ 1.
    #[serde(default)]
    pub val_within_1: u32,
    /// Validation flights within 1 and 5°.
    #[serde(default)]
    pub val_within_1_5deg: u32,
    /// Validation flights within 0.1 and 1°.
    #[serde(default, rename = "val_within_0.1_1deg")]
    pub val_within_0_1_1deg: u32,
    /// Mean T of the validation flights within 1 and 5° (NaN if none).
    #[serde(default = "nan", rename = "val_mean_T", serialize_with = "display")]
    pub val_mean_t: f64,
    /// Mean E of the validation flights within 1 and 5° (NaN if none).
    #[serde(default = "nan", rename = "val_mean_E", serialize_with = "display")]
    pub val_mean_e: f64,
    /// Mean validation error ([`crate::common::validation::ValidationSummary::mean_err`]).
    #[serde(default, serialize_with = "display")]
    pub val_mean_err: f64,
    /// Confirmation flights flown (0: none, the network was not perfect on
    /// the validation set, or the run has no confirmation set).
    #[serde(default)]
    pub conf_flights: u32,
    /// Of them, within |x_T − 100| ≤ 1 and |θ_T − 45°| ≤ 5°.
    #[serde(default)]
    pub conf_within_1_5deg: u32,
}

fn nan() -> f64 {
    f64::NAN
}

impl EvalRow {
    /// The row of an evaluation: the origin flight `f` and the validation
    /// summary `val`, after episode `s`, at `wall_s`.
    pub fn of(
        s: &crate::common::EpisodeSummary,
        wall_s: f64,
        f: &crate::flight::eval::Flight,
        val: &crate::common::validation::ValidationSummary,
    ) -> Self {
        Self {
            episode: s.episode,
            env_steps: s.env_steps,
            grad_steps: s.grad_steps,
            wall_s,
            outcome: f.outcome.clone(),
            x_t: f.x_t,
            theta_t_deg: f.theta_t_deg,
            t: f.t,
            e: f.e,
            val_flights: val.flights,
            val_landed: val.landed,
            val_within_1: val.within_1,
            val_within_1_5deg: val.within_1_5deg,
            val_within_0_1_1deg: val.within_0_1_1deg,
            val_mean_t: val.mean_t,
            val_mean_e: val.mean_e,
            val_mean_err: val.mean_err,
            conf_flights: 0,
            conf_within_1_5deg: 0,
        }
    }

    /// The row with the confirmation flights' summary `conf`.
    pub fn with_confirmation(
        mut self,
        conf: Option<&crate::common::validation::ValidationSummary>,
    ) -> Self {
        if let Some(c) = conf {
            self.conf_flights = c.flights;
            self.conf_within_1_5deg = c.within_1_5deg;
        }
        self
    }

    /// The origin flight's cost under `objective`: T or E.
    pub fn cost(&self, objective: glider_core::Objective) -> f64 {
        match objective {
            glider_core::Objective::Time => self.t,
            glider_core::Objective::Energy => self.e,
        }
    }

    /// Whether it landed within `dx` of x_G and `dtheta_deg` of θ_G.
    pub fn lands_within(&self, dx: f64, dtheta_deg: f64) -> bool {
        self.outcome == glider_core::Outcome::Landed.name()
            && glider_core::lands_within(self.x_t, self.theta_t_deg, dx, dtheta_deg)
    }
}

/// A row type of a log: its header line.
pub trait Row: Serialize + DeserializeOwned {
    /// The header, the field names joined by commas.
    const HEADER: &'static str;
    /// Older headers the reader accepts (the missing fields take their
    /// defaults).
    const LEGACY: &'static [&'static str] = &[];
    /// The episode the row belongs to (the first field).
    fn episode(&self) -> u64;
}

impl Row for EpisodeRow {
    const HEADER: &'static str = "episode,env_steps,x_T,theta_T,T,E,return,outcome";
    fn episode(&self) -> u64 {
        self.episode
    }
}

impl Row for EvalRow {
    const HEADER: &'static str = "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E,\
        val_flights,val_landed,val_within_1,val_within_1_5deg,val_within_0.1_1deg,val_mean_T,\
        val_mean_E,val_mean_err,conf_flights,conf_within_1_5deg";
    /// Before the validation set (issue 12); before the confirmation set.
    const LEGACY: &'static [&'static str] = &[
        "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E",
        "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E,\
        val_flights,val_landed,val_within_1,val_within_1_5deg,val_within_0.1_1deg,val_mean_T,\
        val_mean_E,val_mean_err",
    ];
    fn episode(&self) -> u64 {
        self.episode
    }
}

/// An open log of rows `R`, appended to; it keeps the [`LogMark`] of what
/// it holds (rows, bytes, CRC-32), which a checkpoint records so that a
/// resume can verify the log is the one the checkpoint was written with.
pub struct Log<R> {
    path: PathBuf,
    file: std::io::BufWriter<File>,
    crc: crc32fast::Hasher,
    mark: LogMark,
    _row: std::marker::PhantomData<R>,
}

impl<R: Row> Log<R> {
    /// Creates the log with its header (`keep = None`), or (`keep =
    /// Some(mark)`, a resume) checks that the existing log begins with
    /// exactly the bytes a checkpoint recorded — `mark.rows` whole rows
    /// whose CRC-32 is `mark.crc` — and keeps them. What a killed run wrote
    /// after its last checkpoint (rows of the episodes the resume replays,
    /// or a line cut short by the kill) is dropped; the kept bytes,
    /// unchanged, replace the file atomically (never truncated in place),
    /// so a kill here leaves the old file.
    ///
    /// # Errors
    /// [`LogError::Mismatch`] for a log that differs from what the
    /// checkpoint recorded (edited, truncated, another run's); nothing is
    /// changed then. [`LogError::Io`], [`LogError::Input`].
    pub fn open(path: &Path, keep: Option<&LogMark>) -> Result<Self, LogError> {
        let io = |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = match keep {
            None => format!("{}\n", R::HEADER),
            Some(mark) => {
                if !path.exists() && crate::fsio::gz_twin(path).is_file() {
                    return Err(LogError::Compressed {
                        path: path.to_path_buf(),
                    });
                }
                let old = read_text(path, MAX_CSV_BYTES)?;
                let mismatch = |what: String| LogError::Mismatch {
                    path: path.to_path_buf(),
                    what,
                };
                let n = usize::try_from(mark.bytes).unwrap_or(usize::MAX);
                let Some(kept) = old.get(..n) else {
                    return Err(mismatch(format!(
                        "it holds {} bytes, the checkpoint covers {} ({} rows): rows were removed",
                        old.len(),
                        mark.bytes,
                        mark.rows
                    )));
                };
                let crc = crc32fast::hash(kept.as_bytes());
                let rows = kept.matches('\n').count().saturating_sub(1) as u64;
                if crc != mark.crc || rows != mark.rows || !kept.starts_with(R::HEADER) {
                    return Err(mismatch(format!(
                        "its first {} bytes ({rows} rows) are not the {} rows the checkpoint \
                         recorded (CRC-32 {crc:#010x}, recorded {:#010x}): the log was edited or \
                         belongs to another run",
                        mark.bytes, mark.rows, mark.crc
                    )));
                }
                kept.to_string()
            }
        };
        write_atomic(path, text.as_bytes()).map_err(io)?;
        let f = OpenOptions::new().append(true).open(path).map_err(io)?;
        let mut crc = crc32fast::Hasher::new();
        crc.update(text.as_bytes());
        let mark = LogMark {
            rows: text.matches('\n').count().saturating_sub(1) as u64,
            bytes: text.len() as u64,
            crc: crc.clone().finalize(),
        };
        Ok(Self {
            path: path.to_path_buf(),
            file: std::io::BufWriter::new(f),
            crc,
            mark,
            _row: std::marker::PhantomData,
        })
    }

    /// Appends one row (buffered).
    ///
    /// # Errors
    /// [`LogError::Csv`], [`LogError::Io`].
    pub fn write(&mut self, row: &R) -> Result<(), LogError> {
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::with_capacity(256));
        w.serialize(row).map_err(|source| LogError::Csv {
            path: self.path.clone(),
            source,
        })?;
        let bytes = w.into_inner().map_err(|e| LogError::Io {
            path: self.path.clone(),
            source: std::io::Error::other(e.error().to_string()),
        })?;
        self.file.write_all(&bytes).map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })?;
        self.crc.update(&bytes);
        self.mark.rows += 1;
        self.mark.bytes += bytes.len() as u64;
        self.mark.crc = self.crc.clone().finalize();
        Ok(())
    }

    /// What the log holds so far (after [`Log::sync`], what is on disk).
    pub fn mark(&self) -> LogMark {
        self.mark
    }

    /// Writes the buffered rows and syncs them to the disk.
    ///
    /// # Errors
    /// [`LogError::Io`].
    pub fn sync(&mut self) -> Result<(), LogError> {
        let io = |source| LogError::Io {
            path: self.path.clone(),
            source,
        };
        self.file.flush().map_err(io)?;
        self.file.get_ref().sync_data().map_err(io)
    }
}

/// Every row of the log at `path`, or of its compressed copy `path.gz`
/// when only that exists ([`crate::fsio::open_table`]).
///
/// # Errors
/// [`LogError::Input`] for a missing file, [`LogError::Header`] for another
/// header, [`LogError::Csv`] naming the row that does not parse.
pub fn read<R: Row>(path: &Path) -> Result<Vec<R>, LogError> {
    let file = crate::fsio::open_table(path, MAX_CSV_BYTES)?;
    let mut rdr = csv::Reader::from_reader(file);
    let csv_err = |source| LogError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let header = rdr.headers().map_err(csv_err)?;
    let found = header.iter().collect::<Vec<_>>().join(",");
    if found != R::HEADER && !R::LEGACY.contains(&found.as_str()) {
        return Err(LogError::Header {
            path: path.to_path_buf(),
            header: R::HEADER.into(),
        });
    }
    rdr.deserialize().map(|r| r.map_err(csv_err)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_and_resume_keeps_whole_rows() {
        let d = std::env::temp_dir().join(format!("csvlog-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("evals.csv");
        let row = |episode| EvalRow {
            episode,
            env_steps: 10 * episode,
            grad_steps: 3,
            wall_s: 1.26,
            outcome: "landed".into(),
            x_t: 100.05,
            theta_t_deg: 1e-7,
            t: 120.0,
            e: 0.5,
            val_flights: 2,
            val_landed: 2,
            val_within_1: 1,
            val_within_1_5deg: 1,
            val_within_0_1_1deg: 0,
            val_mean_t: 121.5,
            val_mean_e: f64::NAN,
            val_mean_err: 0.25,
            conf_flights: 8,
            conf_within_1_5deg: 7,
        };
        let mut log = Log::<EvalRow>::open(&p, None).unwrap();
        let mut at3 = None;
        for e in 1..=4 {
            log.write(&row(e)).unwrap();
            if e == 3 {
                at3 = Some(log.mark());
            }
        }
        log.sync().unwrap();
        let at3 = at3.unwrap();
        assert_eq!(at3.rows, 3);
        let text = std::fs::read_to_string(&p).unwrap();
        // The format-string layout: `{}` numbers, one decimal for wall_s.
        assert!(
            text.contains(
                "\n2,20,3,1.3,landed,100.05,0.0000001,120,0.5,2,2,1,1,0,121.5,NaN,0.25,8,7\n"
            ),
            "{text}"
        );
        let back = read::<EvalRow>(&p).unwrap();
        assert_eq!(back.len(), 4);
        assert_eq!(back[1].x_t, 100.05);
        // An edited row before the mark is refused, and the file is kept.
        let edited = text.replacen("\n2,20,", "\nx,20,", 1);
        std::fs::write(&p, &edited).unwrap();
        let e = Log::<EvalRow>::open(&p, Some(&at3)).err().unwrap();
        assert!(matches!(e, LogError::Mismatch { .. }), "{e}");
        assert_eq!(std::fs::read_to_string(&p).unwrap(), edited);
        // So is a log cut before the mark.
        let cut = &text[..at3.bytes as usize - 10];
        std::fs::write(&p, cut).unwrap();
        let e = Log::<EvalRow>::open(&p, Some(&at3)).err().unwrap();
        assert!(e.to_string().contains("rows were removed"), "{e}");
        // A cut line and later episodes past the mark are dropped on resume.
        std::fs::write(&p, format!("{text}5,50,3,1.3,lan")).unwrap();
        let mut again = Log::<EvalRow>::open(&p, Some(&at3)).unwrap();
        assert_eq!(again.mark(), at3);
        again.write(&row(4)).unwrap();
        again.sync().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), text);
        drop(again);
        // A log kept only compressed is read, but not resumed into.
        let gz = crate::fsio::gz_twin(&p);
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut enc, text.as_bytes()).unwrap();
        std::fs::write(&gz, enc.finish().unwrap()).unwrap();
        std::fs::remove_file(&p).unwrap();
        assert_eq!(read::<EvalRow>(&p).unwrap().len(), 4);
        let e = Log::<EvalRow>::open(&p, Some(&at3)).err().unwrap();
        assert!(matches!(e, LogError::Compressed { .. }), "{e}");
        assert!(e.to_string().contains("gunzip -k"), "{e}");
        assert!(!p.exists());
        std::fs::remove_file(&gz).unwrap();
        // A log from before the validation set still reads.
        std::fs::write(&p, "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E\n1,2,3,4.0,landed,100,45,120,1\n").unwrap();
        let old = read::<EvalRow>(&p).unwrap();
        assert_eq!((old[0].val_flights, old[0].val_mean_t.is_nan()), (0, true));
        // And one from before the confirmation set.
        std::fs::write(
            &p,
            "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E,val_flights,val_landed,\
             val_within_1,val_within_1_5deg,val_within_0.1_1deg,val_mean_T,val_mean_E,val_mean_err\n\
             1,2,3,4.0,landed,100,45,120,1,32,32,32,31,20,120,50,0.3\n",
        )
        .unwrap();
        let old = read::<EvalRow>(&p).unwrap();
        assert_eq!((old[0].val_within_1_5deg, old[0].conf_flights), (31, 0));
        // Another header is refused.
        std::fs::write(&p, "a,b\n1,2\n").unwrap();
        assert!(matches!(read::<EvalRow>(&p), Err(LogError::Header { .. })));
        std::fs::remove_dir_all(&d).ok();
    }
}
