//! Build facts for `provenance`: the compiler that built this crate, the build profile, the target
//! and the hash of the workspace's Cargo.lock (so a record names the exact dependency versions).

use std::process::Command;

fn main() {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = Command::new(&rustc)
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=LEGIBLE_BUILD_RUSTC={version}");
    let profile = std::env::var("PROFILE").unwrap_or_else(|_| "unknown".into());
    println!("cargo:rustc-env=LEGIBLE_BUILD_PROFILE={profile}");
    let target = std::env::var("TARGET").unwrap_or_else(|_| "unknown".into());
    println!("cargo:rustc-env=LEGIBLE_BUILD_TARGET={target}");
    let features = std::env::var("CARGO_CFG_TARGET_FEATURE").unwrap_or_default();
    println!("cargo:rustc-env=LEGIBLE_BUILD_TARGET_FEATURES={features}");

    let manifest = std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    // The workspace's lock file (two levels up), else one beside the crate (a packaged build).
    let lock = [
        manifest.join("../../Cargo.lock"),
        manifest.join("Cargo.lock"),
    ]
    .into_iter()
    .find(|p| p.is_file());
    let hash = match &lock {
        Some(p) => {
            println!("cargo:rerun-if-changed={}", p.display());
            use sha2::Digest;
            let bytes = std::fs::read(p).unwrap_or_default();
            sha2::Sha256::digest(&bytes)
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect::<String>()
        }
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=LEGIBLE_BUILD_CARGO_LOCK_SHA256={hash}");
    println!(
        "cargo:rustc-env=LEGIBLE_SOURCE_DIR={}",
        manifest.join("../..").display()
    );
    println!("cargo:rerun-if-changed=build.rs");
}
