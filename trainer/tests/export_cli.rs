//! `glider export --policy FILE --format c|rust --out PATH`: the bytes of
//! the policy file as an aligned C array or Rust static, with the
//! architecture and CRC in a comment; round trip by parsing the text back
//! and by compiling and running the Rust output.

mod common;
use common::glider;
use std::path::{Path, PathBuf};
use std::process::Command;
use trainer::export::parse_exported;

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-export-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn policy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/time-b0.1-r200.policy")
}

#[test]
fn c_and_rust_exports_round_trip() {
    let dir = temp("round-trip");
    let bytes = std::fs::read(policy()).unwrap();
    let crc = u32::from_le_bytes(bytes[bytes.len() - 4..].try_into().unwrap());
    for (format, file) in [("c", "policy.h"), ("rust", "policy.rs")] {
        let out = dir.join(file);
        let o = glider(&[
            "export",
            "--policy",
            policy().to_str().unwrap(),
            "--format",
            format,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(&out).unwrap();
        assert_eq!(parse_exported(&text), bytes, "{format}");
        assert!(
            text.contains("7→64→64→64→1 softsign"),
            "{format}:\n{}",
            &text[..600]
        );
        assert!(text.contains(&format!("CRC-32 {crc:#010x}")), "{format}");
        match format {
            "c" => {
                assert!(text.contains(&format!("#define TIME_B0_1_R200_LEN {}u", bytes.len())));
                assert!(text.contains("#ifndef GLIDER_POLICY_TIME_B0_1_R200_H"));
                assert!(text.contains("extern const uint8_t time_b0_1_r200[TIME_B0_1_R200_LEN];"));
                assert!(text.contains(
                    "const uint8_t time_b0_1_r200[TIME_B0_1_R200_LEN] __attribute__((aligned(4))) = {"
                ));
            }
            _ => {
                assert!(text.contains("#[repr(C, align(4))]"));
                assert!(text.contains("pub static TIME_B0_1_R200: AlignedPolicy<"));
            }
        }
    }
    // The Rust output compiles, is 4-byte aligned and holds the file.
    let main = dir.join("main.rs");
    std::fs::write(
        &main,
        "include!(\"policy.rs\");\n\
         fn main() {\n\
             let b: &[u8] = &TIME_B0_1_R200.0;\n\
             assert_eq!(b.as_ptr() as usize % 4, 0);\n\
             use std::io::Write;\n\
             std::io::stdout().write_all(b).unwrap();\n\
         }\n",
    )
    .unwrap();
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let exe = dir.join("exported");
    let o = Command::new(rustc)
        .args(["--edition", "2021", "-O", "-o"])
        .arg(&exe)
        .arg(&main)
        .output()
        .expect("run rustc");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = Command::new(&exe).output().unwrap();
    assert!(run.status.success());
    assert_eq!(run.stdout, bytes);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_policy_is_one_error_line_and_no_file() {
    let dir = temp("bad");
    let bad = dir.join("bad.policy");
    let mut bytes = std::fs::read(policy()).unwrap();
    bytes[100] ^= 1;
    std::fs::write(&bad, &bytes).unwrap();
    let out = dir.join("out.h");
    for p in [bad.clone(), dir.join("missing.policy")] {
        let o = glider(&[
            "export",
            "--policy",
            p.to_str().unwrap(),
            "--format",
            "c",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.starts_with("error: "), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
