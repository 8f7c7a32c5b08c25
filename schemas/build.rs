//! Compiles `proto/granrot/v1/*.proto` with the pure-Rust `protox` compiler (no system protoc),
//! writes the encoded FileDescriptorSet next to the generated Rust so the crate can embed it in
//! every MCAP schema record; and records the git commit being built (`GRANROT_COMMIT`, for
//! `--version` and the files' `granrot_version`), "unknown" outside a git checkout.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto_dir = PathBuf::from("proto");
    let files = [
        "granrot/v1/particles.proto",
        "granrot/v1/frame.proto",
        "granrot/v1/slices.proto",
        "granrot/v1/diagnostics.proto",
        "granrot/v1/checkpoint.proto",
        "granrot/v1/event.proto",
    ];
    for file in &files {
        println!("cargo:rerun-if-changed=proto/{file}");
    }

    let mut compiler = protox::Compiler::new([&proto_dir])?;
    // Source info keeps the comments in the descriptor so Foxglove and Python show them.
    compiler.include_source_info(true);
    compiler.include_imports(true);
    compiler.open_files(files)?;
    let fds = compiler.file_descriptor_set();

    let out_dir = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out_dir.join("granrot_descriptor_set.bin"),
        compiler.encode_file_descriptor_set(),
    )?;

    prost_build::Config::new().compile_fds(fds)?;
    commit();
    Ok(())
}

/// Sets `GRANROT_COMMIT` to the checked-out commit's short hash; reruns when HEAD moves.
fn commit() {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        println!("cargo:rerun-if-changed={dir}/HEAD");
        println!("cargo:rerun-if-changed={dir}/refs/heads");
        println!("cargo:rerun-if-changed={dir}/packed-refs");
    }
    let hash = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=GRANROT_COMMIT={hash}");
}
