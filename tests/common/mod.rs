//! What several test files share.

/// Runs `roadrig ARGS` from the crate's folder, asserts that it succeeded
/// (its stderr is the message otherwise), and returns its standard output
/// parsed as JSON (the command writes `--json -`).
#[allow(dead_code)]
pub fn roadrig_json<I, S>(args: I) -> serde_json::Value
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("roadrig runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}
