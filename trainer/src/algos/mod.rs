//! The training algorithms, one module each, every one readable top to
//! bottom on the shared parts of [`crate::common`]:
//!
//! - [`racer`]: Racer with ReF-ER (paper section 3.1), the paper's method;
//! - [`naf`]: normalised advantage functions (Gu et al. 2016, paper section 4);
//! - [`ppo`]: proximal policy optimisation (Schulman et al. 2017, paper section 4).

pub mod naf;
pub mod ppo;
pub mod racer;

use crate::common::{AlgoConfig, AlgoName, Algorithm};
use std::path::{Path, PathBuf};

/// Why a config file is refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not TOML, a wrong type, or a field no algorithm has.
    #[error("config {path}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: toml::de::Error,
    },
    /// A field of another algorithm's config.
    #[error("config {path}: `{field}` is a setting of {owner}, not of {algo} (--algo {algo})")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// The field.
        field: String,
        /// The algorithm it belongs to.
        owner: &'static str,
        /// The algorithm being configured.
        algo: &'static str,
    },
    /// An `algo` key that is not a known name or disagrees with `--algo`.
    #[error("config {path}: {what}")]
    Algo {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

fn accepts<C: AlgoConfig>(key: &str, value: &toml::Value) -> bool {
    let mut t = toml::Table::new();
    t.insert(key.into(), value.clone());
    toml::Value::Table(t).try_into::<C>().is_ok()
}

/// Whether `key = value` is a field of algorithm `a`'s config.
fn field_of(a: AlgoName, key: &str, value: &toml::Value) -> bool {
    match a {
        AlgoName::Racer => accepts::<racer::Config>(key, value),
        AlgoName::Naf => accepts::<naf::Config>(key, value),
        AlgoName::Ppo => accepts::<ppo::Config>(key, value),
    }
}

/// The algorithm a config file's `algo` key names, removed from `table`
/// (`None` if it has none).
///
/// # Errors
/// [`ConfigError::Algo`] for an unknown name.
pub fn take_algo(table: &mut toml::Table, path: &Path) -> Result<Option<AlgoName>, ConfigError> {
    let Some(v) = table.remove("algo") else {
        return Ok(None);
    };
    let name = v.as_str().unwrap_or_default();
    AlgoName::parse(name)
        .map(Some)
        .ok_or_else(|| ConfigError::Algo {
            path: path.into(),
            what: format!("algo = {v} is not one of racer, naf, ppo"),
        })
}

/// Algorithm `A`'s config from the fields of a TOML table (without the
/// `algo` key), refusing a field of another algorithm by name.
///
/// # Errors
/// [`ConfigError::Foreign`], [`ConfigError::Parse`].
pub fn config_from_table<A: Algorithm>(
    table: toml::Table,
    path: &Path,
) -> Result<A::Config, ConfigError> {
    for (key, value) in &table {
        if accepts::<A::Config>(key, value) {
            continue;
        }
        let others = [AlgoName::Racer, AlgoName::Naf, AlgoName::Ppo];
        if let Some(owner) = others
            .into_iter()
            .filter(|o| o.as_str() != A::NAME)
            .find(|&o| field_of(o, key, value))
        {
            return Err(ConfigError::Foreign {
                path: path.into(),
                field: key.clone(),
                owner: owner.as_str(),
                algo: A::NAME,
            });
        }
    }
    toml::Value::Table(table)
        .try_into()
        .map_err(|source| ConfigError::Parse {
            path: path.into(),
            source,
        })
}
