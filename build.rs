//! Gives the shared library its SONAME, `libphotofuse.so.<ABI>`, which cargo does not set
//! for cdylibs. While the crate is 0.x the ABI version is the minor version
//! (tests/c_header.rs checks that `ABI_VERSION` agrees).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if target_os == "linux" {
        let major = std::env::var("CARGO_PKG_VERSION_MAJOR").unwrap_or_default();
        let abi = if major == "0" { std::env::var("CARGO_PKG_VERSION_MINOR").unwrap_or_default() } else { major };
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libphotofuse.so.{abi}");
    }
}
