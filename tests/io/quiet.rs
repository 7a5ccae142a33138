//! Quiet success: a `spinoff` run that succeeds prints no line starting with
//! `error` on stderr — with a Vulkan driver installed (Mesa's device-select
//! layer used to print `error: XDG_RUNTIME_DIR is invalid or not set` on
//! every headless run) and without one (`VK_ICD_FILENAMES` pointing at
//! nothing) — while a run that fails still says what failed.

use std::process::Command;

use crate::common;

fn spinoff() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spinoff"));
    // As on a headless server: no session, so no runtime directory.
    c.env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT");
    c
}

fn error_lines(stderr: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(stderr)
        .lines()
        .filter(|l| l.trim_start().to_lowercase().starts_with("error"))
        .map(str::to_string)
        .collect()
}

#[test]
fn a_successful_run_prints_no_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let config = common::pair_config("ideal", 2.0, 10.0, 36.0, 0.0, "");
    let (_, manifest) = common::simulate_into(dir.path(), &config);
    for (label, icd) in [
        ("driver installed", None),
        ("no Vulkan driver", Some("/nonexistent/icd.json")),
    ] {
        let out_dir = dir.path().join(format!("results-{}", icd.is_some()));
        let mut cmd = spinoff();
        cmd.args(["process", "--backend", "auto", "-o"])
            .arg(&out_dir)
            .arg(&manifest);
        if let Some(icd) = icd {
            cmd.env("VK_ICD_FILENAMES", icd);
        }
        let out = cmd.output().expect("run spinoff");
        assert!(
            out.status.success(),
            "{label}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(error_lines(&out.stderr), Vec::<String>::new(), "{label}");
        assert!(out_dir.join("summary.json").is_file(), "{label}");
    }
}

#[test]
fn a_failing_run_still_says_what_failed() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.toml");
    let out = spinoff()
        .args(["process", "-o"])
        .arg(dir.path().join("out"))
        .arg(&missing)
        .output()
        .expect("run spinoff");
    assert_eq!(out.status.code(), Some(1));
    let errors = error_lines(&out.stderr);
    assert!(
        errors.is_empty(),
        "only the `spinoff: error:` line, not a bare `error`: {errors:?}"
    );
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(
        text.contains("spinoff: error:") && text.contains("missing.toml"),
        "{text}"
    );
}
