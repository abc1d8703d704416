//! The committed header is exactly what cbindgen generates from the current code, and its
//! version macros agree with Cargo.toml. `PF_BLESS=1 cargo test --test c_header` rewrites it.

use std::path::PathBuf;

fn version_block() -> String {
    let major = env!("CARGO_PKG_VERSION_MAJOR");
    let minor = env!("CARGO_PKG_VERSION_MINOR");
    let patch = env!("CARGO_PKG_VERSION_PATCH");
    let abi = photofuse::ffi::version::ABI_VERSION;
    format!(
        "#define PF_VERSION_MAJOR {major}\n#define PF_VERSION_MINOR {minor}\n#define PF_VERSION_PATCH {patch}\n\
         #define PF_VERSION_STRING \"{major}.{minor}.{patch}\"\n#define PF_ABI_VERSION {abi}\n\n\
         #if defined(__GNUC__) || defined(__clang__)\n#define PF_MUST_USE __attribute__((warn_unused_result))\n\
         #else\n#define PF_MUST_USE\n#endif\n"
    )
}

fn generate() -> String {
    let crate_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).expect("cbindgen.toml");
    config.after_includes = Some(version_block());
    let mut out = Vec::new();
    cbindgen::Builder::new()
        .with_crate(&crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generation")
        .write(&mut out);
    String::from_utf8(out).expect("utf-8 header")
}

#[test]
fn header_is_fresh() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("include/photofuse.h");
    let generated = generate();
    if std::env::var_os("PF_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write header");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != generated {
        let diff: Vec<String> = committed
            .lines()
            .zip(generated.lines())
            .enumerate()
            .filter(|(_, (a, b))| a != b)
            .take(10)
            .map(|(i, (a, b))| format!("line {}:\n- {a}\n+ {b}", i + 1))
            .collect();
        panic!(
            "include/photofuse.h is stale ({} vs {} lines). First differences:\n{}\nRegenerate with: PF_BLESS=1 cargo test --test c_header",
            committed.lines().count(),
            generated.lines().count(),
            diff.join("\n")
        );
    }
}

#[test]
fn version_macros_match_cargo() {
    let header = generate();
    assert!(header.contains(&format!("#define PF_VERSION_STRING \"{}\"", env!("CARGO_PKG_VERSION"))));
    assert!(header.contains(&format!("#define PF_ABI_VERSION {}", photofuse::ffi::version::ABI_VERSION)));
    // While 0.x, the ABI version follows the minor version.
    if env!("CARGO_PKG_VERSION_MAJOR") == "0" {
        assert_eq!(photofuse::ffi::version::ABI_VERSION.to_string(), env!("CARGO_PKG_VERSION_MINOR"));
    }
}
