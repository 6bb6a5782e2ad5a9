//! `glider export`: a policy file as a C array or a Rust static.
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use trainer::export::{export_source, identifier, Format};
use trainer::flight::eval::read_policy;

/// Write a policy file as source code for firmware: a 4-byte-aligned C
/// array or a Rust `static` with `#[repr(align(4))]`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The policy file.
    #[arg(long)]
    pub policy: PathBuf,
    /// `c` (a `.h`/`.c` array) or `rust` (a `.rs` static).
    #[arg(long, value_enum)]
    pub format: Format,
    /// The source file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `glider export`.
///
/// # Errors
/// An unreadable or invalid policy file, I/O.
pub fn run(a: ExportArgs) -> Result<()> {
    trainer::fsio::check_output(&a.out)?;
    let bytes = read_policy(&a.policy)?;
    let stem = a
        .policy
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = identifier(&stem, a.format);
    let text = export_source(bytes.as_bytes(), a.format, &name)
        .with_context(|| format!("{} is not a valid policy file", a.policy.display()))?;
    trainer::fsio::write_output(&a.out, text.as_bytes())?;
    eprintln!(
        "wrote {} ({} bytes as `{name}`)",
        a.out.display(),
        bytes.as_bytes().len()
    );
    Ok(())
}
