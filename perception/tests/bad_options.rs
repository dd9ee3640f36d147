//! Absurd option values end with a clear message and exit code 2 (bad
//! usage), never a panic, and before any process is started or waited on.

use std::process::Command;

#[test]
fn absurd_options_are_refused_with_exit_code_2() {
    let cases: &[&[&str]] = &[
        &["run", "--idle-timeout=1e20"],
        &["run", "--threads", "1000"],
        &["run", "--nms=-0.5"],
        &["run", "--nms", "NaN"],
        &["run", "--nms", "5"],
        &["run", "--threshold", "NaN"],
    ];
    for args in cases {
        duqim_testkit::assert_usage_error(env!("CARGO_BIN_EXE_duqim-perception"), args, None);
    }
    // `eval` checks Adj-Net's options as `run` does, before it reads any data.
    for (args, names) in [
        (
            &["eval", "--data", ".", "--threshold", "1.5"],
            "--threshold",
        ),
        (&["eval", "--data", ".", "--nms", "inf"], "--nms"),
    ] {
        duqim_testkit::assert_usage_error(
            env!("CARGO_BIN_EXE_duqim-perception"),
            args,
            Some(names),
        );
    }
}

#[test]
fn a_model_path_that_names_a_directory_says_so() {
    let out = Command::new(env!("CARGO_BIN_EXE_duqim-perception"))
        .args(["run", "--model", env!("CARGO_MANIFEST_DIR")])
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("a directory, not a model file"), "{err}");
}
