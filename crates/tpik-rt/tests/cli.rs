//! The `tpik-rt` binary: bad flags and files exit with code 2 and a message naming the
//! cause; a run stops at `--duration` or SIGTERM with a JSON summary on stdout (zero
//! allocations in its loop) and exit code 0.

mod common;

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{state, workspace};
use tpik_rt::Client;
use tpik_rt::protocol::Reason;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tpik-rt"));
    c.current_dir(workspace());
    c
}

fn run(args: &[&str]) -> Output {
    bin()
        .args(args)
        .args(["--duration", "0.2", "--bind", "127.0.0.1:0"])
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn fails(args: &[&str], needles: &[&str]) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_flags_and_files_exit_2_naming_the_cause() {
    fails(&["--rate", "0"], &["--rate", "above 0"]);
    fails(&["--rate", "20000"], &["--rate 20000", "at most 10000"]);
    fails(&["--rate", "fast"], &["--rate", "not a number"]);
    fails(&["--rate", "NaN"], &["--rate", "not finite"]);
    fails(&["--state-timeout", "-1"], &["--state-timeout"]);
    fails(&["--max-object-age", "0"], &["--max-object-age"]);
    fails(&["--peer", "localhost"], &["--peer"]);
    fails(&["--peer", "0.0.0.0:5000"], &["--peer 0.0.0.0:5000"]);
    fails(&["--peer", "127.0.0.1:0"], &["--peer 127.0.0.1:0"]);
    fails(&["--spin-us", "20000"], &["--spin-us 20000", "period"]);
    fails(&["--realtime-priority", "100"], &["--realtime-priority"]);
    fails(&["--frobnicate"], &["--frobnicate"]);
    fails(
        &["--model", "urdf/missing.urdf"],
        &["--model", "urdf/missing.urdf"],
    );
    fails(
        &["--model", "config/trident.toml"],
        &["--model", "config/trident.toml"],
    );
    fails(
        &["--stack", "config/missing.toml"],
        &["--stack", "config/missing.toml"],
    );
    fails(
        &["--stack", "urdf/trident.urdf"],
        &["--stack", "urdf/trident.urdf"],
    );
    fails(&["--action", "dance"], &["--action \"dance\"", "grasp"]);
    // a stack naming a link the model lacks
    fails(
        &[
            "--model",
            "urdf/g500_eca4.urdf",
            "--stack",
            "config/trident_dual.toml",
        ],
        &["--stack on --model"],
    );
    // cooperating: the agent, its addresses, the object's level, the policy
    let coop = |bind: &str, peer: &str, extra: &[&str], needles: &[&str]| {
        let mut a = vec![
            "--stack",
            "config/trident_coop.toml",
            "--coop-bind",
            bind,
            "--coop-peer",
            peer,
        ];
        a.extend_from_slice(extra);
        fails(&a, needles);
    };
    let (any, peer) = ("127.0.0.1:0", "127.0.0.1:47499");
    fails(&["--agent", "c"], &["--agent", "`c`", "`a` or `b`"]);
    fails(
        &["--agent", "a"],
        &["--agent needs --coop-bind and --coop-peer"],
    );
    fails(&["--coop-rate", "5"], &["--agent"]);
    coop(
        any,
        peer,
        &["--agent", "a", "--object-level", "pipe"],
        &["--object-level \"pipe\"", "no level"],
    );
    coop(
        any,
        peer,
        &["--agent", "b", "--stale-after", "0"],
        &["--stale-after", "above 0"],
    );
    coop(
        any,
        peer,
        &["--agent", "b", "--coop-rate", "-1"],
        &["--coop-rate", "above 0"],
    );
    coop(
        any,
        "0.0.0.0:5000",
        &["--agent", "a"],
        &["--coop-peer 0.0.0.0:5000"],
    );
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    coop(
        &addr,
        peer,
        &["--agent", "a"],
        &[&format!("--coop-bind {addr}")],
    );
    // an address in use
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let out = bin()
        .args(["--duration", "0.2", "--bind", &addr])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("--bind {addr}")), "{err}");
}

#[test]
fn help_exits_0() {
    let out = bin().arg("--help").output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("--state-timeout"));
}

fn json_lines(stdout: &[u8]) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

/// Starts the binary as the peer of a client; gives the client and the child.
fn serve(
    args: &[&str],
) -> (
    Client,
    std::process::Child,
    BufReader<std::process::ChildStdout>,
) {
    let mut client = Client::bind(
        "127.0.0.1:0".parse().unwrap(),
        "127.0.0.1:9".parse().unwrap(),
    )
    .unwrap();
    let peer = client.local_addr().unwrap().to_string();
    let mut child = bin()
        .args(["--bind", "127.0.0.1:0", "--peer", &peer, "--rate", "200"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let start: serde_json::Value = serde_json::from_str(&line).unwrap();
    assert_eq!(start["tpik_rt"], "start");
    assert_eq!(start["dof"], 13);
    client.set_server(start["bind"].as_str().unwrap().parse().unwrap());
    (client, child, out)
}

fn rest(mut out: BufReader<std::process::ChildStdout>) -> Vec<serde_json::Value> {
    let mut buf = Vec::new();
    std::io::Read::read_to_end(&mut out, &mut buf).unwrap();
    json_lines(&buf)
}

#[test]
fn a_run_reports_json_and_stops_at_its_duration() {
    let (mut client, mut child, out) = serve(&["--duration", "1.5", "--report", "0.4"]);
    // states until the loop ends its run on its own (a bound that only catches a hang)
    let t0 = Instant::now();
    let mut ok = 0;
    let mut seq = 0;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "it never stopped");
        seq += 1;
        if let Ok(c) = client.exchange(&state(seq), Duration::from_millis(200))
            && c.reason == Reason::Ok
        {
            ok += 1;
        }
    };
    assert_eq!(status.code(), Some(0));
    // how many depends on the machine's load; that they were answered does not
    assert!(ok > 0, "{ok} commands ok");
    let lines = rest(out);
    let summary = lines.last().unwrap();
    assert_eq!(summary["tpik_rt"], "summary");
    assert_eq!(
        lines.iter().filter(|l| l["tpik_rt"] == "summary").count(),
        1
    );
    // every 0.4 s of the loop's clock (a report the printer has not taken yet is replaced)
    assert!(lines.iter().filter(|l| l["tpik_rt"] == "interval").count() >= 1);
    assert_eq!(summary["allocations"], 0, "{summary}");
    assert_eq!(summary["process_allocations"], 0, "{summary}");
    assert!(summary["counters"]["accepted"].as_u64().unwrap() >= ok);
    // it ran until its duration, on its own clock (how many cycles depends on the load)
    assert!(summary["cycles"].as_u64().unwrap() > 0);
    assert!(summary["elapsed_s"].as_f64().unwrap() >= 1.5, "{summary}");
    for k in ["p50", "p99", "max"] {
        assert!(summary["cycle_us"][k].as_f64().unwrap() > 0.0);
    }
    assert!(summary["rss_kib"]["now"].as_u64().unwrap() > 0);
    let err = String::from_utf8_lossy(&child.wait_with_output().unwrap().stderr).to_string();
    assert!(err.contains("tpik-rt summary"), "{err}");
}

#[test]
fn sigterm_and_sigint_stop_it_with_a_summary() {
    for signal in [libc::SIGTERM, libc::SIGINT] {
        let (mut client, child, out) = serve(&[]);
        let c = client.exchange(&state(1), Duration::from_secs(5)).unwrap();
        assert_eq!(c.reason, Reason::Ok);
        // SAFETY: signalling our own child.
        assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
        let output = child.wait_with_output().unwrap();
        assert_eq!(output.status.code(), Some(0), "signal {signal}");
        let lines = rest(out);
        let summary = lines.last().unwrap();
        assert_eq!(summary["tpik_rt"], "summary");
        assert_eq!(summary["counters"]["accepted"], 1);
    }
}
