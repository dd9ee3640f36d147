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
    ];
    for args in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_duqim-perception"))
            .args(*args)
            .output()
            .expect("the binary runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        // One logging style: the error goes through `tracing` (level and target), not a bare eprintln.
        assert!(
            err.contains(" ERROR ") && err.contains(": "),
            "{args:?}: not logged through tracing: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        let option = args[1].split('=').next().unwrap_or(args[1]);
        assert!(
            err.contains(option),
            "{args:?} does not name {option}: {err}"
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
