//! Subcommands of the `glider` binary, one module each.
pub mod eval;
pub mod export;
pub mod hil;
pub mod imitate;
pub mod oc;
pub mod plot;
pub mod robustness;
pub mod simulate;
pub mod study;
pub mod sweep;
pub mod train;

/// The training config TOML at `path` as a table with the path it is named
/// by in errors, or an empty table named `(none)` without one (the
/// defaults): what `glider train` and `glider imitate` read.
///
/// # Errors
/// An unreadable file or invalid TOML, naming the file.
pub fn read_config_table(
    path: Option<&std::path::Path>,
) -> anyhow::Result<(toml::Table, std::path::PathBuf)> {
    match path {
        Some(p) => {
            let text = trainer::fsio::read_text(p, trainer::fsio::MAX_CONFIG_BYTES)?;
            let t: toml::Table = text
                .parse()
                .map_err(|e| anyhow::Error::new(e).context(format!("config {}", p.display())))?;
            Ok((t, p.to_path_buf()))
        }
        None => Ok((toml::Table::new(), std::path::PathBuf::from("(none)"))),
    }
}

/// The value parsers of numeric options: each accepts a negative number as
/// a value (so `--steps -5` is answered with the range, not as an unknown
/// flag) and refuses what is out of range in one line, as `--beta` does.
///
/// A whole number of at least 1.
pub fn at_least_one(s: &str) -> Result<u64, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if n >= 1 && n <= i128::from(u64::MAX) => Ok(n as u64),
        Ok(n) => Err(format!("must be at least 1, got {n}")),
        Err(_) => Err(format!("must be a whole number, got {s:?}")),
    }
}

/// A whole number of at least 0.
pub fn whole_number(s: &str) -> Result<u64, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if n >= 0 && n <= i128::from(u64::MAX) => Ok(n as u64),
        Ok(n) => Err(format!("must be at least 0, got {n}")),
        Err(_) => Err(format!("must be a whole number, got {s:?}")),
    }
}

/// A finite number greater than 0.
pub fn positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!("must be finite and greater than 0, got {x}")),
        Err(_) => Err(format!("must be a number, got {s:?}")),
    }
}
