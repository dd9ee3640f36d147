//! The launcher (scripts/launch.sh) with all four processes in lockstep.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

static SERIAL: Mutex<()> = Mutex::new(());

use duqim_testkit::{alive, bin_dir, root};

/// The iceoryx2 files the launcher with PID `pid` left of its systems
/// (`launch-<pid>-<episode>/`): another iceoryx2 user on the machine does not count.
fn leftovers(pid: u32, episodes: usize) -> Vec<PathBuf> {
    (0..episodes)
        .flat_map(|k| duqim_shared::services::leftovers(&format!("launch-{pid}-{k}/")))
        .collect()
}

fn out_dir(name: &str) -> PathBuf {
    duqim_testkit::out_dir("duqim-launch", name)
}

fn launch(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new("bash");
    c.current_dir(root())
        .arg("scripts/launch.sh")
        .args([
            "--bin-dir",
            bin_dir().to_str().unwrap(),
            "--perception",
            "oracle",
        ])
        .args(["--out", out.to_str().unwrap()])
        .args(extra);
    c
}

/// Runs the launcher to the end with `extra`, and fails the test with its
/// stderr if it did not succeed.
fn launch_ok(out: &Path, extra: &[&str]) -> std::process::Output {
    let result = launch(out, extra).output().unwrap();
    assert!(
        result.status.success(),
        "launcher failed: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    result
}

/// Every process the launcher named as started (`... (pid N)` in its log)
/// has ended.
fn assert_started_gone<'a>(launcher_log: impl Iterator<Item = &'a str>) {
    for line in launcher_log.filter(|l| l.contains("(pid ")) {
        let pid: u32 = line
            .rsplit("(pid ")
            .next()
            .unwrap()
            .trim_end_matches(')')
            .parse()
            .unwrap();
        assert!(!alive(pid), "pid {pid} still running: {line}");
    }
}

#[test]
fn an_episode_clears_a_stack_in_order_and_everything_stops_cleanly() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = out_dir("stack");
    let child = launch(
        &out,
        &["--scene", "planner/tests/stack.toml", "--max-actions", "12"],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let launcher = child.id();
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "launcher failed: {stderr}");
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(stdout.contains("episode (Duqim)"), "{stdout}");
    let json = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .find(|e| e.file_name().to_string_lossy().ends_with(".json"))
        .expect("episode JSON");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json.path()).unwrap()).unwrap();
    assert_eq!(v["objects"], 4, "{v}");
    assert_eq!(v["cleared"], 4, "{v}");
    assert_eq!(v["completed"], true, "{v}");
    assert_eq!(v["order_errors"], 0, "{v}");
    // One grasp per object, or three when the box brings the board up with it
    // (once in CI at c5b2d47 the box, turned 25° on the board, was closed on
    // 66 mm wide with the fingertips at the board's top, and both arrived in
    // the drop-off box): a double pick, not an order error.
    assert!(v["grasp_attempts"].as_u64().unwrap() >= 3, "{v}");
    // The can (2) before the box (1) before the board (0), if the board had a
    // grasp of its own.
    let order: Vec<u64> = v["actions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["success"] == true)
        .map(|a| a["object"].as_u64().unwrap())
        .collect();
    let at = |id| order.iter().position(|&o| o == id);
    let (can, box_) = (at(2).expect("the can"), at(1).expect("the box"));
    assert!(can < box_, "order {order:?}");
    assert!(at(0).is_none_or(|board| box_ < board), "order {order:?}");
    // Every event the four processes logged names the episode (a log file
    // also holds what a process reports on stdout at its end, such as the
    // controller's latency table).
    for name in [
        "duqim-sim",
        "duqim-controller",
        "duqim-perception",
        "duqim-planner",
    ] {
        let log = std::fs::read_to_string(out.join(format!("{name}.log"))).unwrap();
        let events: Vec<&str> = log
            .lines()
            .filter(|l| {
                [" INFO ", " WARN ", " ERROR "]
                    .iter()
                    .any(|lv| l.contains(lv))
            })
            .collect();
        assert!(events.len() >= 2, "{name}: {log}");
        for line in events {
            assert!(
                line.starts_with("episode=oracle-orderly-duqim-stack-run0 "),
                "{name}: an event without the episode's stamp: {line:?}"
            );
        }
    }
    // Every child is gone and nothing is left in shared memory.
    assert_started_gone(stderr.lines());
    let left = leftovers(launcher, 1);
    assert!(
        left.is_empty(),
        "stale iceoryx2 files after the launcher: {left:?}"
    );
}

#[test]
fn a_cup_on_a_support_it_hides_is_set_down_not_dropped() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = out_dir("cup-on-package");
    launch_ok(
        &out,
        &[
            "--scene",
            "planner/tests/cup_on_package.toml",
            "--grasp-model",
            "models/grasp_object.onnx",
            "--max-actions",
            "4",
        ],
    );
    let v = episode_json(&out);
    // Let go where the pads' view of the floor put it (at 9de26c5), the cup
    // fell 5.8 cm onto the drop-off floor and broke (1.06 m/s, survives 0.6).
    let cup = &v["actions"][0];
    assert_eq!(cup["object"], 1, "the cup first: {v}");
    assert_eq!(cup["success"], true, "{v}");
    assert_eq!(cup["damaged"], serde_json::json!([]), "{v}");
    assert_eq!(v["broken"], 0, "{v}");
    assert_eq!(v["cleared"], 2, "{v}");
}

/// The episode JSON that `launch` left in `out`, parsed.
fn episode_json(out: &Path) -> serde_json::Value {
    let json = std::fs::read_dir(out)
        .unwrap()
        .filter_map(|e| e.ok())
        .find(|e| e.file_name().to_string_lossy().ends_with(".json"))
        .expect("episode JSON");
    serde_json::from_str(&std::fs::read_to_string(json.path()).unwrap()).unwrap()
}

/// Busy threads on every core until dropped: a loaded machine.
struct Load {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Load {
    fn start() -> Self {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let threads = (0..cores)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[test]
fn a_lockstep_episode_repeats_exactly_on_a_loaded_machine() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let run = |name: &str, extra: &[&str]| {
        let out = out_dir(name);
        let mut args = vec!["--scene", "planner/tests/stack.toml", "--max-actions", "12"];
        args.extend_from_slice(extra);
        launch_ok(&out, &args);
        let mut v = episode_json(&out);
        let wall = v["wall_seconds"].as_f64().unwrap();
        // The one figure of wall time; everything else is the robot's.
        v.as_object_mut().unwrap().remove("wall_seconds");
        (v, wall)
    };
    // Spinning on a quiet machine, then sleeping between turns (as episodes
    // side by side do) on a loaded one.
    let (quiet, quiet_wall) = run("repeat-quiet", &[]);
    let (loaded, loaded_wall) = {
        let _load = Load::start();
        run("repeat-loaded", &["--lockstep-sleep"])
    };
    let (a, b) = (quiet.as_object().unwrap(), loaded.as_object().unwrap());
    let differ: Vec<String> = a
        .keys()
        .chain(b.keys())
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| format!("{k}: {:?} then {:?}", a.get(k), b.get(k)))
        .collect();
    assert!(
        differ.is_empty(),
        "the episode differs on a loaded machine (wall {quiet_wall:.1} s, then {loaded_wall:.1} s): {differ:#?}"
    );
    assert!(a["grasp_attempts"].as_u64().unwrap() >= 3, "{quiet}");
}

#[test]
fn a_crashed_child_stops_everything_with_exit_code_3() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = out_dir("crash");
    let mut child = launch(
        &out,
        &["--family", "orderly", "--seed", "1", "--max-actions", "40"],
    )
    .stderr(Stdio::piped())
    .stdout(Stdio::null())
    .spawn()
    .unwrap();
    // Read stderr on a thread to the end (a closed pipe would kill the launcher).
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in stderr.lines().map_while(|l| l.ok()) {
            let _ = tx.send(line);
        }
    });
    let mut pids = Vec::new();
    let mut sim = None;
    while let Ok(line) = rx.recv_timeout(Duration::from_secs(60)) {
        if let Some(p) = line.split("(pid ").nth(1) {
            let pid: u32 = p.trim_end_matches(')').parse().unwrap();
            pids.push(pid);
            if line.contains("duqim-sim") {
                sim = Some(pid);
            }
            if line.contains("duqim-perception") {
                break;
            }
        }
    }
    // Let the episode get going, then kill the simulator hard.
    std::thread::sleep(Duration::from_secs(2));
    let sim = sim.expect("the launcher names the simulator's pid");
    Command::new("kill")
        .args(["-9", &sim.to_string()])
        .status()
        .unwrap();
    let t = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "launcher did not stop after the crash"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(status.code(), Some(3));
    for pid in pids {
        assert!(!alive(pid), "pid {pid} survived the crash of duqim-sim");
    }
}

#[test]
fn the_latency_probe_times_every_frame_in_realtime_and_refuses_lockstep() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = out_dir("latency");
    let result = launch_ok(
        &out,
        &[
            "--scene",
            "planner/tests/stack.toml",
            "--latency-frames",
            "20",
        ],
    );
    let stdout = String::from_utf8_lossy(&result.stdout);
    let total = stdout
        .lines()
        .find(|l| l.contains("frame captured → decision"))
        .unwrap_or_else(|| panic!("no total row in {stdout}"));
    let cells: Vec<f64> = total
        .split('|')
        .skip(2)
        .filter_map(|c| c.trim().parse().ok())
        .collect();
    // frames, p50, p90, p99, p99.9, max: ordered, positive, below the 60 s timeout.
    assert_eq!(cells.len(), 6, "{total}");
    assert_eq!(cells[0], 20.0, "{total}");
    assert!(
        cells[1] > 0.0 && cells.windows(2).skip(1).all(|w| w[0] <= w[1]),
        "{total}"
    );
    assert!(cells[5] < 60_000.0, "{total}");

    // The probe itself refuses simulated (lockstep) stamps.
    let bin = bin_dir();
    let prefix = format!("latency-lockstep-{}/", std::process::id());
    std::fs::create_dir_all(&out).unwrap();
    // Started one by one, each once the previous reports ready (as the launcher does).
    let start = |name: &str, args: &[&str]| {
        let log = out.join(format!("{name}-lockstep.log"));
        let child = Command::new(bin.join(name))
            .args(args)
            .args(["--prefix", &prefix])
            .current_dir(root())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        let t = Instant::now();
        while !std::fs::read_to_string(&log)
            .unwrap_or_default()
            .contains("ready")
        {
            assert!(
                t.elapsed() < Duration::from_secs(60),
                "{name} never became ready"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        child
    };
    let mut sim = start(
        "duqim-sim",
        &[
            "run",
            "--scene",
            "planner/tests/stack.toml",
            "--camera-period",
            "0",
        ],
    );
    let mut controller = start("duqim-controller", &["run", "--robot", "sim", "--lockstep"]);
    let mut perception = start("duqim-perception", &["run", "--backend", "oracle"]);
    let probe = Command::new(bin.join("duqim-planner"))
        .args([
            "latency",
            "--frames",
            "3",
            "--timeout",
            "20",
            "--prefix",
            &prefix,
        ])
        .output()
        .unwrap();
    for c in [&mut sim, &mut perception, &mut controller] {
        let _ = Command::new("kill")
            .args(["-TERM", &c.id().to_string()])
            .status();
        let _ = c.wait();
    }
    let err = String::from_utf8_lossy(&probe.stderr);
    assert_eq!(probe.status.code(), Some(2), "{err}");
    assert!(err.contains("--realtime"), "{err}");
}

#[test]
fn pointed_at_a_real_robot_the_launcher_refuses_what_a_real_cell_lacks() {
    // The oracle reads simulator ground truth; a real cell has none.
    let out = out_dir("fci-oracle");
    let o = launch(&out, &["--robot", "fci", "--robot-ip", "127.0.0.1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--perception adjnet"));
    // Adj-Net, but no camera driver configured: refused before starting anything.
    let o = launch(
        &out,
        &[
            "--robot",
            "fci",
            "--robot-ip",
            "127.0.0.1",
            "--perception",
            "adjnet",
        ],
    )
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("CAMERA_CMD"), "{err}");
    assert!(
        !out.join("duqim-controller.log").exists(),
        "nothing was started"
    );
}

#[test]
fn sigterm_to_the_launcher_mid_grasp_stops_the_planner_first_and_tears_down_in_seconds() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = out_dir("sigterm");
    let mut child = launch(
        &out,
        &["--scene", "planner/tests/stack.toml", "--max-actions", "12"],
    )
    .stderr(Stdio::piped())
    .stdout(Stdio::null())
    .spawn()
    .unwrap();
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in stderr.lines().map_while(|l| l.ok()) {
            let _ = tx.send(line);
        }
    });
    // Wait until the planner is in its first grasp (the arm moving).
    let log = out.join("duqim-planner.log");
    let t = Instant::now();
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("grasp object")
    {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "no grasp began in 120 s"
        );
        assert!(child.try_wait().unwrap().is_none(), "launcher ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let t = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "launcher still running 10 s after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let took = t.elapsed();
    assert_eq!(status.code(), Some(130));
    // Well inside the 5 s SIGKILL fallback: every process stopped on its own.
    assert!(took < Duration::from_secs(4), "teardown took {took:?}");
    let lines: Vec<String> = rx.try_iter().collect();
    assert_started_gone(lines.iter().map(String::as_str));
    // The planner stopped at the signal: no grasp began after it.
    let planner = std::fs::read_to_string(&log).unwrap();
    assert!(planner.contains("stopped by a signal"), "{planner}");
    let after = planner.split("stopped by a signal").nth(1).unwrap_or("");
    assert!(!after.contains("grasp object"), "{planner}");
    let left = leftovers(child.id(), 1);
    assert!(left.is_empty(), "stale iceoryx2 files: {left:?}");
}

/// A cell description the processes refuse stops the launch as bad set-up
/// (exit 2), with the file and what was wrong with it in the message.
#[test]
fn a_workcell_the_simulator_refuses_is_bad_set_up_and_named() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let good = std::fs::read_to_string(root().join("config/workcell.toml")).unwrap();
    let bad = std::env::temp_dir().join(format!("duqim-bad-cell-{}.toml", std::process::id()));
    std::fs::write(
        &bad,
        good.replacen("wall_height = 0.06", "wall_height = 6.0", 1),
    )
    .unwrap();
    let out = out_dir("badcell");
    let result = launch(
        &out,
        &[
            "--scene",
            "planner/tests/stack.toml",
            "--workcell",
            bad.to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    let _ = std::fs::remove_file(&bad);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("workcell description") && stderr.contains("wall_height = 6"),
        "{stderr}"
    );
    assert_started_gone(stderr.lines());
}

#[test]
fn bad_planner_settings_are_refused_before_any_process_starts() {
    let conf = std::fs::read_to_string(root().join("config/launch.conf")).unwrap();
    for (from, to) in [
        ("H_TH=0.45", "H_TH=0.9"),
        ("H_TH=0.45", "H_TH=NaN"),
        ("SAFE_THRESHOLD=0.5", "SAFE_THRESHOLD=-1"),
        ("MAX_ACTIONS=80", "MAX_ACTIONS=lots"),
    ] {
        assert!(
            conf.contains(from),
            "config/launch.conf no longer sets {from}"
        );
        let path = std::env::temp_dir().join(format!("duqim-bad-{}.conf", std::process::id()));
        std::fs::write(&path, conf.replace(from, to)).unwrap();
        let out = out_dir("badconf");
        let result = launch(&out, &["--config", path.to_str().unwrap()])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{to}: {stderr}");
        assert!(
            !stderr.contains("started"),
            "{to}: a process started: {stderr}"
        );
        let name = to.split('=').next().unwrap();
        assert!(stderr.contains(name), "{to}: {stderr}");
        let _ = std::fs::remove_file(&path);
    }
}

#[test]
fn a_camera_the_model_cannot_take_is_named_at_once_not_after_the_reply_timeout() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let conf = std::fs::read_to_string(root().join("config/launch.conf")).unwrap();
    assert!(conf.contains("CAMERA_WIDTH=320") && conf.contains("CAMERA_HEIGHT=240"));
    assert!(conf.contains("REPLY_TIMEOUT=60"));
    let path = std::env::temp_dir().join(format!("duqim-640-{}.conf", std::process::id()));
    std::fs::write(
        &path,
        conf.replace("CAMERA_WIDTH=320", "CAMERA_WIDTH=640")
            .replace("CAMERA_HEIGHT=240", "CAMERA_HEIGHT=480"),
    )
    .unwrap();
    let out = out_dir("camera640");
    let t = Instant::now();
    let result = launch(
        &out,
        &[
            "--config",
            path.to_str().unwrap(),
            "--perception",
            "adjnet",
            "--grasps",
            "analytic",
            "--scene",
            "planner/tests/stack.toml",
        ],
    )
    .output()
    .unwrap();
    let took = t.elapsed();
    let _ = std::fs::remove_file(&path);
    let stderr = String::from_utf8_lossy(&result.stderr);
    let planner = std::fs::read_to_string(out.join("duqim-planner.log")).unwrap_or_default();
    // The episode fails (exit 1), with perception's reason, long before the
    // 60 s the planner would wait for a silent perception.
    assert_eq!(result.status.code(), Some(1), "{stderr}\n{planner}");
    assert!(took < Duration::from_secs(45), "took {took:?}");
    assert!(
        planner.contains("duqim-perception refused 3 frames")
            && planner.contains("640×480")
            && planner.contains("320×240"),
        "{planner}"
    );
    assert!(
        !planner.contains("is duqim-perception running"),
        "{planner}"
    );
}

#[test]
fn a_failed_start_stops_what_it_started_and_calls_none_of_its_files_stale() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // A grasp model that is not ONNX: perception exits before it is ready,
    // after the simulator and the controller started.
    let bad = std::env::temp_dir().join(format!("duqim-bad-model-{}.onnx", std::process::id()));
    std::fs::write(&bad, b"not an onnx model").unwrap();
    let out = out_dir("failedstart");
    let child = launch(
        &out,
        &[
            "--scene",
            "planner/tests/stack.toml",
            "--grasp-model",
            bad.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let launcher = child.id();
    let result = child.wait_with_output().unwrap();
    let _ = std::fs::remove_file(&bad);
    let stderr = String::from_utf8_lossy(&result.stderr);
    // Perception refused its set-up (exit 2), so the launcher exits 2 too.
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("duqim-perception exited (code 2) before duqim-perception was ready"),
        "{stderr}"
    );
    assert!(!stderr.contains("more iceoryx2 files"), "{stderr}");
    assert_started_gone(stderr.lines());
    let left = leftovers(launcher, 1);
    assert!(left.is_empty(), "stale iceoryx2 files: {left:?}");
}

#[test]
fn each_of_several_episodes_keeps_its_own_process_logs() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = out_dir("two");
    launch_ok(
        &out,
        &[
            "--family",
            "orderly",
            "--seed",
            "1",
            "--max-actions",
            "1",
            "--episodes",
            "2",
        ],
    );
    let mut episodes: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    episodes.sort();
    assert_eq!(episodes.len(), 2, "{episodes:?}");
    for ep in &episodes {
        let stem = ep.file_stem().unwrap().to_string_lossy().into_owned();
        for name in [
            "duqim-sim",
            "duqim-controller",
            "duqim-perception",
            "duqim-planner",
        ] {
            let log = out.join(format!("{stem}.{name}.log"));
            let text =
                std::fs::read_to_string(&log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
            // Each file is its own episode's: its events carry that
            // episode's stamp, whose scene is the JSON's seed.
            let seed = stem.rsplit('-').next().unwrap();
            let stamp = format!("episode=oracle-orderly-duqim-scene{seed}-run0 ");
            let events: Vec<&str> = text.lines().filter(|l| l.contains(" INFO ")).collect();
            assert!(!events.is_empty(), "{}: {text}", log.display());
            assert!(
                events.iter().all(|l| l.starts_with(&stamp)),
                "{}: not all of {stamp}: {text}",
                log.display()
            );
        }
    }
    // No unnamed logs left over from the last episode.
    assert!(!out.join("duqim-sim.log").exists());
}
