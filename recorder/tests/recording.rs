//! The recorder beside a whole lockstep episode (`scripts/launch.sh --record`):
//! the recording is read back with the Python rerun-sdk and checked against
//! the episode JSON, and recording does not change the episode.

use std::path::{Path, PathBuf};
use std::process::Command;

use duqim_testkit::{bin_dir, root};

fn python() -> PathBuf {
    let p = root().join(".venv/bin/python");
    assert!(
        p.exists(),
        "{} is missing: run `bash training/setup_venv.sh` (scripts/test.sh does)",
        p.display()
    );
    p
}

fn out_dir(name: &str) -> PathBuf {
    duqim_testkit::out_dir("duqim-record", name)
}

/// Runs the stack scene's episode; `--record` when `record`. The episode JSON.
fn episode(out: &Path, record: bool) -> (PathBuf, serde_json::Value) {
    let mut c = Command::new("bash");
    c.current_dir(root())
        .arg("scripts/launch.sh")
        .args(["--bin-dir", bin_dir().to_str().unwrap()])
        .args(["--perception", "oracle", "--policy", "duqim"])
        .args(["--scene", "planner/tests/stack.toml", "--max-actions", "12"])
        .args(["--out", out.to_str().unwrap()]);
    if record {
        c.arg("--record");
    }
    let r = c.output().unwrap();
    assert!(
        r.status.success(),
        "launcher failed: {}",
        String::from_utf8_lossy(&r.stderr)
    );
    let json = std::fs::read_dir(out)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|e| e == "json"))
        .expect("episode JSON");
    let v = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (json, v)
}

#[test]
fn a_recorded_episode_reads_back_as_it_ran_and_runs_as_without_the_recorder() {
    let plain = out_dir("plain");
    let (_, without) = episode(&plain, false);
    let out = out_dir("recorded");
    let (json, with) = episode(&out, true);
    // Lockstep episodes repeat exactly; a recorder that slowed or steered
    // anything would show here.
    assert_eq!(
        with["actions"], without["actions"],
        "recording changed the episode"
    );
    assert_eq!(with["robot_seconds"], without["robot_seconds"]);
    let rrd = json.with_extension("rrd");
    assert!(rrd.exists(), "no recording beside {}", json.display());
    let check = Command::new(python())
        .arg(root().join("recorder/tests/read_back.py"))
        .args([&rrd, &json])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success(),
        "the recording does not match the episode:\n{}\n{stdout}",
        String::from_utf8_lossy(&check.stderr)
    );
    let rows: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // The support graph in the image and in 3-D, and the fused belief.
    for entity in [
        "/world/camera/support",
        "/world/support",
        "/belief/fused",
        "/belief/p_not_eps",
        "/world/truth/support",
        "/motion/status",
    ] {
        assert!(
            rows["rows"][entity].as_u64().unwrap_or(0) > 0,
            "{entity} missing: {stdout}"
        );
    }
    // The recorder's own account: nothing refused or lost in this episode.
    let log = std::fs::read_to_string(out.join("duqim-recorder.log")).unwrap();
    let table: Vec<&str> = log
        .lines()
        .skip_while(|l| !l.starts_with("service"))
        .collect();
    assert!(
        table.len() > 5,
        "no summary table in the recorder's log: {log}"
    );
    for line in &table[1..] {
        let cols: Vec<&str> = line.split_whitespace().collect();
        let (refused, lost) = (cols[cols.len() - 2], cols[cols.len() - 1]);
        assert_eq!((refused, lost), ("0", "0"), "{line}\n{log}");
    }
}

#[test]
fn bad_options_are_usage_errors_that_say_what_to_change() {
    let exe = env!("CARGO_BIN_EXE_duqim-recorder");
    for (args, says) in [
        (&["run", "--out", "/tmp/x.txt"][..], ".rrd"),
        (
            &["run", "--out", "/tmp/x.rrd", "--state-period-ms", "0"],
            "--state-period-ms",
        ),
        (
            &[
                "run",
                "--out",
                "/tmp/x.rrd",
                "--queue",
                "4",
                "--frame-queue",
                "8",
            ],
            "--frame-queue",
        ),
    ] {
        duqim_testkit::assert_usage_error(exe, args, Some(says));
    }
    // A recording that cannot be written: the job failed (1), and says where.
    let r = Command::new(exe)
        .args(["run", "--out", "/nonexistent-dir/x.rrd"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("/nonexistent-dir/x.rrd") && err.contains("writable"),
        "{err}"
    );
}
