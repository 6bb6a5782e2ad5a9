//! Every file the trainer writes whole goes through one helper,
//! `trainer::fsio::write_atomic` (temporary file, fsync, rename): no raw
//! `fs::write`, `File::create` or `csv::Writer::from_path` anywhere else in
//! `trainer/src` (test modules aside).

use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_raw_writes_outside_the_atomic_helper() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(files.len() > 20, "found {} files", files.len());
    let mut raw = Vec::new();
    for f in &files {
        if f.ends_with("fsio.rs") {
            continue;
        }
        let text = std::fs::read_to_string(f).unwrap();
        // Code before the file's test module.
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        for (i, line) in code.lines().enumerate() {
            let l = line.trim_start();
            if l.starts_with("//") {
                continue;
            }
            for pat in ["fs::write(", "File::create(", "Writer::from_path("] {
                if l.contains(pat) {
                    raw.push(format!("{}:{}: {}", f.display(), i + 1, l));
                }
            }
        }
    }
    assert!(raw.is_empty(), "raw writes:\n{}", raw.join("\n"));
}
