//! The committed C header `include/glider_policy.h` is what cbindgen
//! generates from this crate now. `GLIDER_BLESS=1` rewrites it.

use std::path::Path;

#[test]
fn committed_header_matches_cbindgen() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8 header");
    let path = dir.join("include").join("glider_policy.h");
    if std::env::var("GLIDER_BLESS").as_deref() == Ok("1") {
        std::fs::write(&path, &generated).expect("write the header");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is stale: regenerate it with `GLIDER_BLESS=1 cargo test -p policy-runtime-capi --test header`",
        path.display()
    );
    // The constants the header states by value agree with the runtime.
    assert!(generated.contains(&format!(
        "#define GLIDER_FORMAT_VERSION {}",
        policy_runtime::FORMAT_VERSION
    )));
    assert_eq!(
        policy_runtime_capi::GLIDER_MAX_NAME_LEN,
        policy_runtime::MAX_NAME_LEN
    );
    assert_eq!(
        policy_runtime_capi::GLIDER_MAX_HIDDEN_LAYERS,
        policy_runtime::MAX_HIDDEN_LAYERS
    );
    assert_eq!(
        policy_runtime_capi::GLIDER_N_FEATURES,
        glider_core::N_FEATURES
    );
}
