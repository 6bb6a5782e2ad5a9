//! Helpers shared by the integration tests of the `glider` command line.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `glider` binary with `args` (standard input closed, output
/// captured) and waits for it.
pub fn glider(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_glider"))
        .args(args)
        .output()
        .expect("run glider")
}

/// Runs the `glider` binary with `args` in `cwd` and waits for it.
pub fn glider_in(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_glider"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run glider")
}

/// A fresh, empty temporary directory for test `name` of this process.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-t-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A tiny Racer config (seconds per run) for tests that need a run.
pub const TINY: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\n\
                        substeps = 10\ncheckpoint_every = 4\nvalidation_starts = 0\n";

/// Writes [`TINY`] to `dir/tiny.toml`.
pub fn tiny_config(dir: &Path) -> PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(&p, TINY).unwrap();
    p
}

/// Every file under `dir` with a digest of its bytes, sorted by path (what
/// a command must leave unchanged when it refuses).
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, u64)> {
    use std::hash::{Hash, Hasher};
    let digest = |b: &[u8]| {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        b.hash(&mut h);
        h.finish()
    };
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let ft = std::fs::symlink_metadata(&p).unwrap().file_type();
            if ft.is_dir() {
                out.push((p.clone(), 0));
                stack.push(p);
            } else if ft.is_file() {
                out.push((p.clone(), digest(&std::fs::read(&p).unwrap())));
            } else {
                out.push((p, 1));
            }
        }
    }
    out.sort();
    out
}

/// The standard error of `o` as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Puts the committed (0.1, 200) policies in as the exported policies of
/// finished sweep cells in `dir`: each `(cell name, objective)` gets
/// `policies/OBJECTIVE-b0.1-r200.{policy,json}` as `cells/NAME/NAME.*`.
pub fn stand_in_policies(dir: &Path, cells: &[(&str, &str)]) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    for (cell, obj) in cells {
        let c = dir.join("cells").join(cell);
        std::fs::create_dir_all(&c).unwrap();
        for ext in ["policy", "json"] {
            std::fs::copy(
                root.join(format!("policies/{obj}-b0.1-r200.{ext}")),
                c.join(format!("{cell}.{ext}")),
            )
            .unwrap();
        }
    }
}
