//! Absurd option values end with a clear message and exit code 2 (bad
//! usage), never a panic, and before any process is started or waited on.

#[test]
fn absurd_options_are_refused_with_exit_code_2() {
    let cases: &[&[&str]] = &[
        &["latency", "--seconds", "18446744073709551615"],
        &["latency", "--seconds", "0"],
    ];
    for args in cases {
        duqim_testkit::assert_usage_error(env!("CARGO_BIN_EXE_duqim-controller"), args, None);
    }
}
