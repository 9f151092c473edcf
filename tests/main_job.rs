//! The main job as a user runs it: the `tpik` binary on the simulated TRIDENT mission writes
//! its log and plots and prints its summary; bad input exits 2 naming the culprit.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
const MCAP_MAGIC: [u8; 8] = [0x89, b'M', b'C', b'A', b'P', b'0', b'\r', b'\n'];

/// A fresh folder under cargo's temporary directory for integration tests.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    if dir.exists() {
        std::fs::remove_dir_all(&dir).expect("the old output folder is removable");
    }
    dir
}

fn tpik(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tpik"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the tpik binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.len() > 24,
        "{} is too short for a PNG",
        path.display()
    );
    assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
    assert_eq!(&bytes[12..16], b"IHDR", "{}: no IHDR first", path.display());
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    // A blank canvas of this size compresses to a few kB; a drawn figure is far larger.
    assert!(
        bytes.len() > 20_000,
        "{} holds only {} bytes: a blank figure?",
        path.display(),
        bytes.len()
    );
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

#[test]
fn trident_writes_log_plots_and_summary() {
    let out = fresh_dir("main_job_trident");
    let run = tpik(&["--out", out.to_str().expect("a UTF-8 path")]);
    let stdout = text(&run.stdout);
    let stderr = text(&run.stderr);
    assert_eq!(
        run.status.code(),
        Some(0),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    for line in [
        "tpik: scenario trident (seed 0",
        "grasped:                    yes, at t = ",
        "min joint-limit margin:     ",
        "min manipulability μ:       ",
        "bound μ_min = 0.015: above it",
        "max step in q̇ reference:    ",
        "end-effector error:         final ",
        "real-time factor:           ",
        "result: success",
    ] {
        assert!(stdout.contains(line), "no `{line}` in:\n{stdout}");
    }
    for name in [
        "fig3_activations.png",
        "fig4_qdot.png",
        "fig5_manipulability.png",
    ] {
        let path = out.join(name);
        assert!(
            stdout.contains(&format!("plot: {}", path.display())),
            "{name} not reported:\n{stdout}"
        );
        let (w, h) = png_size(&path);
        assert!(
            (400..=4000).contains(&w) && (300..=4000).contains(&h),
            "{name} is {w}x{h}"
        );
    }
    let log = out.join("trident.mcap");
    let bytes = std::fs::read(&log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
    assert!(bytes.len() > 1000, "the log holds {} bytes", bytes.len());
    assert_eq!(bytes[..8], MCAP_MAGIC, "the log does not start as MCAP");
    assert_eq!(
        bytes[bytes.len() - 8..],
        MCAP_MAGIC,
        "the log does not end as MCAP"
    );
}

#[test]
fn no_log_no_plots_writes_nothing() {
    let out = fresh_dir("main_job_nothing");
    let run = tpik(&[
        "--out",
        out.to_str().expect("a UTF-8 path"),
        "--no-log",
        "--no-plots",
        "--duration",
        "1",
    ]);
    let stdout = text(&run.stdout);
    assert_eq!(
        run.status.code(),
        Some(1),
        "a 1 s run cannot grasp:\n{stdout}"
    );
    assert!(
        stdout.contains("grasped:                    NO"),
        "{stdout}"
    );
    assert!(stdout.contains("result: FAILED"), "{stdout}");
    assert!(!out.exists(), "{} was made", out.display());
}

#[test]
fn unknown_scenario_exits_2_naming_it() {
    let out = fresh_dir("main_job_unknown");
    let run = tpik(&[
        "--scenario",
        "nonexistent",
        "--out",
        out.to_str().expect("a UTF-8 path"),
    ]);
    let stderr = text(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("nonexistent"), "{stderr}");
    assert!(!out.exists(), "{} was made", out.display());
}

/// Runs the binary with `args`, no log and no plots; asserts it refused them (exit 2) and
/// returns what it said.
fn refused(args: &[&str]) -> String {
    let run = tpik(&[args, &["--no-log", "--no-plots"]].concat());
    let stderr = text(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{args:?}: {stderr}");
    stderr
}

#[test]
fn unknown_field_exits_2_naming_it() {
    let stderr = refused(&["--set", "foo=1"]);
    assert!(stderr.contains("unknown field `foo`"), "{stderr}");
}

#[test]
fn messages_speak_the_scenario_files_language() {
    // a table given a number: the field's TOML kind, not the Rust type behind it
    let stderr = refused(&["--set", "current=1"]);
    assert!(stderr.contains("expected a table of fields"), "{stderr}");
    assert!(!stderr.contains("Spec"), "{stderr}");
    // the built-in scenarios as a plain list
    let stderr = refused(&["--scenario", "nope"]);
    assert!(
        stderr.contains("(trident, station_keeping, dual_arm_transport, cooperative_transport)"),
        "{stderr}"
    );
    // a negative seed is a seed out of range, not an unknown option
    for seed in ["-1", "x"] {
        let stderr = refused(&["--seed", seed]);
        assert!(
            stderr.contains("a seed is a whole number from 0"),
            "{stderr}"
        );
    }
    let stderr = refused(&["--duration", "-1"]);
    assert!(stderr.contains("duration"), "{stderr}");
}

#[test]
fn malformed_override_exits_2() {
    let stderr = refused(&["--set", "foo"]);
    assert!(stderr.contains("`foo` is not KEY=VALUE"), "{stderr}");
}

#[test]
fn overrides_reach_the_scenario() {
    let run = tpik(&[
        "--set",
        "seed=5",
        "--seed",
        "7",
        "--set",
        "duration=30",
        "--duration",
        "0.5",
        "--no-log",
        "--no-plots",
    ]);
    let stdout = text(&run.stdout);
    assert_eq!(run.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("scenario trident (seed 7, at most 0.5 s)"),
        "--seed and --duration win over --set:\n{stdout}"
    );
    assert!(stdout.contains("simulated 0.50 s"), "{stdout}");
}

#[test]
fn kinematic_mission_is_still_there() {
    let run = tpik(&["--kinematic"]);
    let stdout = text(&run.stdout);
    assert_eq!(run.status.code(), Some(0), "{stdout}{}", text(&run.stderr));
    assert!(stdout.contains("tpik: kinematic TRIDENT grasp"), "{stdout}");
    assert!(stdout.contains("t [s]"), "{stdout}");
    assert!(stdout.contains("grasp pose reached at t = "), "{stdout}");
}

#[test]
fn kinematic_rejects_simulator_options() {
    let run = tpik(&["--kinematic", "--no-plots"]);
    assert_eq!(run.status.code(), Some(2), "{}", text(&run.stderr));
}

#[test]
fn hardware_in_the_loop_without_a_loop_exits_2_naming_it() {
    // port 9 (discard): nothing answers there
    let run = tpik(&[
        "--hil",
        "127.0.0.1:9",
        "--hil-bind",
        "127.0.0.1:0",
        "--no-log",
        "--no-plots",
    ]);
    let stderr = text(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("remote controller") && stderr.contains("tpik-rt"),
        "{stderr}"
    );
}

#[test]
fn a_campaign_writes_its_table_summary_and_plots() {
    let out = fresh_dir("campaign");
    let o = tpik(&[
        "campaign",
        "--seeds",
        "0..2",
        "--sweep",
        "current.mean.0=0.1,1e300",
        "--duration",
        "2",
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = text(&o.stdout);
    // the runs in a 1e300 m/s current diverge: rows with their error, exit 1 (not all succeeded)
    assert_eq!(o.status.code(), Some(1), "{stdout}{}", text(&o.stderr));
    assert!(stdout.contains("4 runs on 2 workers"), "{stdout}");
    assert!(stdout.contains("2 failed to simulate"), "{stdout}");
    assert!(
        stdout.contains("success by current.mean.0: 0.1: 0/2, 1e300: 0/2"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("campaign.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    assert!(csv.lines().nth(3).unwrap().contains("diverged"), "{csv}");
    let json = std::fs::read_to_string(out.join("campaign.json")).unwrap();
    assert!(json.contains("\"runs\": 4"), "{json}");
    for name in [
        "campaign_success_current_mean_0.png",
        "campaign_goal_times.png",
        "campaign_margins.png",
    ] {
        assert_eq!(png_size(&out.join(name)), (1400, 800), "{name}");
    }
}

#[test]
fn a_bad_campaign_spec_exits_2_naming_it() {
    for (args, named) in [
        (
            &["campaign", "--sweep", "current.mean.0=0:1"][..],
            "sweep `current.mean.0=0:1`",
        ),
        (
            &["campaign", "--sweep", "current.speed=0,1"],
            "current.speed",
        ),
        (&["campaign", "--seeds", "3..1"], "seeds: `3..1`"),
    ] {
        let o = tpik(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let stderr = text(&o.stderr);
        assert!(stderr.contains(named), "{args:?}: {stderr}");
    }
}

#[test]
fn ctrl_c_stops_a_campaign_and_writes_the_runs_it_has() {
    let out = fresh_dir("campaign_stopped");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tpik"))
        .args([
            "campaign",
            "--scenario",
            "station_keeping",
            "--seeds",
            "0..8",
            "--jobs",
            "2",
            "--no-plots",
            "--out",
            out.to_str().unwrap(),
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("the tpik binary runs");
    // each 630 s station-keeping run takes seconds of wall time: Ctrl-C once the first line
    // says the runs are starting (the handler is in place before it)
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    std::io::BufRead::read_line(&mut stdout, &mut first).unwrap();
    assert!(first.starts_with("tpik campaign: scenario"), "{first}");
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(kill.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{rest}");
    assert!(rest.contains("stopped by Ctrl-C"), "{rest}");
    // fewer rows than runs: those that finished, and those stopped under way (how many of
    // each depends on when the signal came; that each is one or the other does not)
    let csv = std::fs::read_to_string(out.join("campaign.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(rows.len() < 8, "{csv}");
    assert!(csv.lines().next().unwrap().ends_with(",error"), "{csv}");
    for r in &rows {
        assert!(
            r.ends_with(',') || r.contains("the run was stopped at t ="),
            "{r}"
        );
    }
}

#[test]
fn two_agents_run_from_the_main_binary_with_their_log() {
    let out = fresh_dir("cooperative");
    let o = tpik(&[
        "--scenario",
        "cooperative_transport",
        "--duration",
        "3",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = text(&o.stdout);
    // 3 s is too short to arrive: it ran, and failed its goal
    assert_eq!(o.status.code(), Some(1), "{stdout}{}", text(&o.stderr));
    assert!(stdout.contains("not arrived"), "{stdout}");
    assert!(stdout.contains("internal wrench (RMS)"), "{stdout}");
    assert!(stdout.contains("link: 60 messages sent"), "{stdout}");
    let log = out.join("cooperative_transport.mcap");
    assert!(std::fs::metadata(&log).unwrap().len() > 10_000);
    // the same as a ROS 2 bag (its contents: tests/python/test_log_values.py)
    let o = tpik(&[
        "--scenario",
        "cooperative_transport",
        "--duration",
        "0.5",
        "--log-format",
        "ros2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(out.join("cooperative_transport/metadata.yaml").exists());
}

#[test]
fn agent_stacks_are_written_for_tpik_rt_and_hil_takes_one_loop_per_agent() {
    let out = fresh_dir("agent_stacks");
    let o = tpik(&[
        "--scenario",
        "cooperative_transport",
        "--agent-stacks",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    // each a stack of its own: b's vehicle slower, each grasp the one its gripper has
    let stacks: Vec<tpik_core::config::StackConfig> = ["a", "b"]
        .iter()
        .map(|k| {
            let p = out.join(format!("{k}.toml"));
            tpik_core::config::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        })
        .collect();
    let linear =
        |s: &tpik_core::config::StackConfig| s.velocity_limits.as_ref().unwrap().vehicle_linear;
    assert_eq!((linear(&stacks[0]), linear(&stacks[1])), (0.5, 0.05));
    assert_ne!(stacks[0].levels, stacks[1].levels, "the grasps differ");
    // one loop for two agents, two for one robot, stacks for a robot alone: refused
    let hil = ["--hil", "127.0.0.1:9"];
    let o = tpik(&[&["--scenario", "cooperative_transport"][..], &hil].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("takes two loops"),
        "{}",
        text(&o.stderr)
    );
    let o = tpik(&[&hil[..], &hil].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("one loop"), "{}", text(&o.stderr));
    let o = tpik(&["--agent-stacks", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("not a cooperative one"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn ros2_without_a_controller_exits_2_naming_what_nobody_is_on() {
    let run = tpik(&[
        "--ros2",
        "--domain-id",
        "231",
        "--ros2-wait",
        "0.5",
        "--no-log",
        "--no-plots",
    ]);
    let stdout = text(&run.stdout);
    let stderr = text(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stdout.contains("on ROS 2 (domain 231, frames enu)"),
        "{stdout}"
    );
    assert!(
        stderr.contains("no controller on the bus within 0.5 s")
            && stderr.contains("joint_velocity_commands, vehicle_velocity_command"),
        "{stderr}"
    );
}

#[test]
fn ros2_flags_out_of_range_or_out_of_place_exit_2() {
    for (args, words) in [
        (
            &["--ros2", "--command-timeout", "0"][..],
            "--command-timeout 0",
        ),
        (&["--ros2", "--ros2-wait", "-1"][..], "--ros2-wait -1"),
        (&["--ros2", "--frames", "xyz"][..], "`xyz`"),
        (&["--frames", "ned"][..], "--ros2"),
        (
            &["--ros2", "--scenario", "cooperative_transport"][..],
            "two agents",
        ),
    ] {
        let mut all = args.to_vec();
        all.extend(["--no-log", "--no-plots", "--domain-id", "230"]);
        let run = tpik(&all);
        let stderr = text(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(words), "{args:?}: {stderr}");
    }
}

#[test]
fn a_campaign_whose_runs_all_succeed_exits_0_and_says_so() {
    let out = fresh_dir("campaign_succeeded");
    let out = out.to_str().unwrap();
    let campaign = |duration: &str| {
        let args = [
            "campaign",
            "--scenario",
            "trident",
            "--seeds",
            "0..2",
            "--duration",
        ];
        tpik(&[&args[..], &[duration, "--no-plots", "--out", out]].concat())
    };
    let o = campaign("30");
    let stdout = text(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{stdout}{}", text(&o.stderr));
    assert!(
        stdout.contains("2 of 2 runs succeeded (100.0 %)"),
        "{stdout}"
    );
    let summary = std::fs::read_to_string(Path::new(out).join("campaign.json")).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert_eq!(summary["success_rate"].as_f64(), Some(1.0));
    // 8 s, short of the grasp: runs that do not succeed make exit code 1
    assert_eq!(campaign("8").status.code(), Some(1));
}
