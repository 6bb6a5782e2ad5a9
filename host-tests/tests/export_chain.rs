//! Export → file → validate → fly, with the file corrupted on the way:
//! truncated, one bit flipped, wrong magic, wrong version (with and
//! without a recomputed CRC), trailing bytes, an edited architecture, and
//! a valid file of the wrong architecture. The runtime reports the specific
//! `DecodeError` (or `ShapeError`), and `glider eval --policy FILE` exits
//! with code 2 and a one-line message that names the problem.

use host_tests::{fresh_temp_dir, glider_binary};
use policy_runtime::{
    crc32, encode, AlignedBytes, Controller, DecodeError, DynController, Policy, PolicySpec,
    PolicyView, ShapeError, FORMAT_VERSION,
};
use std::path::{Path, PathBuf};
use std::process::Command;
use trainer::common::evaluate::{actor_spec, encode_spec};
use trainer::flight::eval::{fly, Precision};
mod common;

/// A trainer network of hidden widths `hidden`, exported by the trainer.
fn exported(hidden: &[usize]) -> (PolicySpec, Vec<u8>) {
    let racer = common::seeded_racer(hidden, 3);
    let spec = actor_spec(&racer, "export_chain", None).expect("export");
    let bytes = encode_spec(&spec).expect("encode").as_bytes().to_vec();
    (spec, bytes)
}

/// Decodes `bytes` as a file read from disk would be (aligned copy).
fn decode(bytes: &[u8]) -> Result<(), DecodeError> {
    let a = AlignedBytes::new(bytes);
    PolicyView::from_bytes(a.as_bytes()).map(|_| ())
}

/// Rewrites the CRC (last four bytes) to match the bytes before it.
fn fix_crc(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = crc32(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

/// `glider eval --policy path`: (exit code, stderr).
fn eval_cli(path: &Path) -> (Option<i32>, String) {
    let out = Command::new(glider_binary())
        .arg("eval")
        .arg("--policy")
        .arg(path)
        .output()
        .expect("run glider eval");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Asserts `glider eval` refuses the file with exit code 2 and one line
/// `error: …` containing every one of `words` (case-insensitive).
fn assert_cli_refuses(path: &Path, what: &str, words: &[&str]) -> String {
    let (code, stderr) = eval_cli(path);
    assert_eq!(code, Some(2), "{what}: exit code; stderr: {stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{what}: not one line: {stderr:?}");
    let line = lines[0];
    assert!(line.starts_with("error: "), "{what}: `{line}`");
    let lower = line.to_lowercase();
    for w in words {
        assert!(
            lower.contains(&w.to_lowercase()),
            "{what}: `{line}` does not say `{w}`"
        );
    }
    eprintln!("{what}: exit 2, `{line}`");
    line.to_string()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write");
    p
}

#[test]
fn the_intact_file_flies() {
    let dir = fresh_temp_dir("export_chain_ok");
    let (_, bytes) = exported(&[64, 64]);
    let path = write(&dir, "ok.policy", &bytes);
    let read = AlignedBytes::read(&path).expect("read");
    assert_eq!(read.as_bytes(), &bytes[..]);
    Controller::<64, 64, 0, 1>::from_bytes(read.as_bytes()).expect("valid");
    let f = fly(read.as_bytes(), 0.0, 0.0, Precision::F32).expect("flies");
    let out = Command::new(glider_binary())
        .args(["eval", "--policy"])
        .arg(&path)
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).starts_with(&f.outcome));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn truncated_files_are_truncated() {
    let dir = fresh_temp_dir("export_chain_trunc");
    let (_, bytes) = exported(&[64, 64]);
    let n = bytes.len();
    for len in [0, 1, 3, 4, 5, 10, 40, n / 2, n - 5, n - 4, n - 1] {
        assert_eq!(
            decode(&bytes[..len]),
            Err(DecodeError::Truncated),
            "truncated to {len} of {n} bytes"
        );
    }
    // Every length, on a small file.
    let (_, small) = exported(&[8]);
    for len in 0..small.len() {
        assert_eq!(decode(&small[..len]), Err(DecodeError::Truncated), "{len}");
    }
    let p = write(&dir, "truncated.policy", &bytes[..n / 2]);
    assert_cli_refuses(&p, "truncated to half", &["truncated"]);
    let p = write(&dir, "empty.policy", &[]);
    assert_cli_refuses(&p, "empty file", &["truncated"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn one_flipped_bit_is_always_refused() {
    let dir = fresh_temp_dir("export_chain_flip");
    // Every bit of a small exported file: never accepted; in the parameter
    // block (or the CRC) always a checksum error.
    let (spec, small) = exported(&[8]);
    let n = small.len();
    let params_at = n - 4 - 4 * spec.arch.param_count();
    let mut kinds = std::collections::BTreeMap::<String, usize>::new();
    for byte in 0..n {
        for bit in 0..8 {
            let mut b = small.clone();
            b[byte] ^= 1 << bit;
            let r = decode(&b);
            assert!(r.is_err(), "flip of byte {byte} bit {bit} accepted");
            if byte >= params_at {
                assert!(
                    matches!(r, Err(DecodeError::BadChecksum { .. })),
                    "flip of byte {byte} bit {bit} (parameters/CRC): {r:?}"
                );
            }
            let key = format!("{:?}", r.unwrap_err());
            let key = key.split([' ', '(']).next().unwrap_or("").to_string();
            *kinds.entry(key).or_default() += 1;
        }
    }
    eprintln!(
        "all {} single-bit flips of a {n}-byte file refused: {kinds:?}",
        8 * n
    );

    // In a paper-sized file: a weight and the CRC.
    let (spec, bytes) = exported(&[64, 64]);
    let n = bytes.len();
    let params_at = n - 4 - 4 * spec.arch.param_count();
    for (at, what) in [
        (params_at + 4 * 100 + 2, "a weight's exponent"),
        (n - 1, "the CRC"),
    ] {
        let mut b = bytes.clone();
        b[at] ^= 0x10;
        assert!(
            matches!(decode(&b), Err(DecodeError::BadChecksum { .. })),
            "{what}: {:?}",
            decode(&b)
        );
        let p = write(&dir, "flipped.policy", &b);
        assert_cli_refuses(&p, &format!("one bit of {what} flipped"), &["checksum"]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wrong_magic_version_trailing_bytes() {
    let dir = fresh_temp_dir("export_chain_version");
    let (_, bytes) = exported(&[64, 64]);
    // The version is the varint at byte 4 (1 → 0x01).
    assert_eq!(bytes[4], FORMAT_VERSION as u8);
    for v in [0u8, 2, 0x7f] {
        let mut b = bytes.clone();
        b[4] = v;
        // The version is checked before the CRC, so it is reported with the
        // old CRC as well as with a recomputed one.
        assert_eq!(
            decode(&b),
            Err(DecodeError::UnsupportedVersion { found: v.into() }),
            "version {v}, stale CRC"
        );
        fix_crc(&mut b);
        assert_eq!(
            decode(&b),
            Err(DecodeError::UnsupportedVersion { found: v.into() }),
            "version {v}, CRC recomputed"
        );
        let p = write(&dir, "version.policy", &b);
        assert_cli_refuses(&p, &format!("version {v}"), &["version", &v.to_string()]);
    }
    let mut b = bytes.clone();
    b[0] = b'X';
    assert_eq!(decode(&b), Err(DecodeError::BadMagic));
    let p = write(&dir, "magic.policy", &b);
    assert_cli_refuses(&p, "wrong magic", &["magic"]);
    let mut b = bytes.clone();
    b.extend_from_slice(&[0, 0, 0]);
    assert_eq!(decode(&b), Err(DecodeError::TrailingBytes { extra: 3 }));
    let p = write(&dir, "trailing.policy", &b);
    assert_cli_refuses(&p, "3 trailing bytes", &["3 bytes"]);
    let p = dir.join("missing.policy");
    let line = assert_cli_refuses(&p, "missing file", &["missing.policy"]);
    assert!(
        line.matches("(os error").count() <= 1,
        "the cause is repeated: `{line}`"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wrong_architecture() {
    let dir = fresh_temp_dir("export_chain_arch");
    let (spec, bytes) = exported(&[64, 64]);
    let a = AlignedBytes::new(&bytes);
    // A valid file whose sizes differ from the compiled ones.
    assert_eq!(
        Controller::<128, 128, 128, 1>::from_bytes(a.as_bytes()).err(),
        Some(DecodeError::ArchitectureMismatch)
    );
    assert_eq!(
        Controller::<64, 64, 64, 1>::from_bytes(a.as_bytes()).err(),
        Some(DecodeError::ArchitectureMismatch)
    );
    assert_eq!(
        Controller::<64, 0, 0, 1>::from_bytes(a.as_bytes()).err(),
        Some(DecodeError::ArchitectureMismatch)
    );
    assert_eq!(
        Policy::<5, 64, 64, 0, 1>::from_bytes(a.as_bytes()).err(),
        Some(DecodeError::ArchitectureMismatch)
    );
    assert!(Controller::<64, 64, 0, 1>::from_bytes(a.as_bytes()).is_ok());

    // The architecture edited in the header (CRC recomputed): the hidden
    // widths are the varints after the input count (bytes 5: inputs = 7,
    // 6: two hidden layers, 7 and 8: 64, 64).
    assert_eq!(&bytes[5..9], &[7, 2, 64, 64]);
    let mut b = bytes.clone();
    b[8] = 32;
    fix_crc(&mut b);
    assert!(
        matches!(decode(&b), Err(DecodeError::WrongParamCount { .. })),
        "{:?}",
        decode(&b)
    );
    let p = write(&dir, "width.policy", &b);
    assert_cli_refuses(&p, "a hidden width edited 64 → 32", &["parameter"]);
    let mut b = bytes.clone();
    b[8] = 0;
    fix_crc(&mut b);
    assert!(
        matches!(decode(&b), Err(DecodeError::InvalidArchitecture(_))),
        "{:?}",
        decode(&b)
    );
    let p = write(&dir, "zero-width.policy", &b);
    assert_cli_refuses(&p, "a hidden width edited 64 → 0", &["architecture"]);

    // A valid policy that does not take the glider's 7 features.
    let mut five = spec.clone();
    five.arch = policy_runtime::Arch::new(5, &[64, 64], spec.arch.activation(), 1).expect("arch");
    five.mean.truncate(5);
    five.scale.truncate(5);
    // 64 rows of 7 inputs + bias → 64 rows of 5 + bias.
    let mut w = Vec::new();
    for r in 0..64 {
        w.extend_from_slice(&spec.weights[r * 7..r * 7 + 5]);
    }
    w.extend_from_slice(&spec.weights[64 * 7..]);
    five.weights = w;
    let b = encode(&five).expect("encode");
    let ab = AlignedBytes::new(&b);
    let view = PolicyView::from_bytes(ab.as_bytes()).expect("a valid 5-input policy");
    assert_eq!(DynController::new(view).err(), Some(ShapeError::Input));
    assert_eq!(
        Controller::<64, 64, 0, 1>::from_bytes(ab.as_bytes()).err(),
        Some(DecodeError::ArchitectureMismatch)
    );
    let p = write(&dir, "five-inputs.policy", &b);
    assert_cli_refuses(&p, "a 5-input policy", &["input"]);
    let _ = std::fs::remove_dir_all(&dir);
}
