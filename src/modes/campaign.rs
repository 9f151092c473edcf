//! `tpik campaign`: many runs on every core, their table, summary and figures.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use tpik::sim::campaign::{self, Options, Sweep};

#[derive(clap::Args, Debug)]
pub struct CampaignArgs {
    /// A built-in scenario (trident, station_keeping, dual_arm_transport) or a scenario file.
    #[arg(long, default_value = "trident")]
    scenario: String,
    /// The seeds: A..B (B excluded), A..=B, or one seed.
    #[arg(long, default_value = "0..10")]
    seeds: String,
    /// A swept field, KEY=START:STOP:COUNT (evenly spaced, both ends included) or
    /// KEY=V1,V2,...; repeat for more (every combination runs), e.g.
    /// `current.mean.0=0.0:0.3:7` (an array's element by its index).
    #[arg(long = "sweep", value_name = "SPEC")]
    sweep: Vec<String>,
    /// Override a scenario field in every run, as for the mission (`KEY=VALUE`).
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = crate::parse_override)]
    set: Vec<(String, toml::Value)>,
    /// Longest simulated time of each run, s (overrides the scenario's `duration`).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Worker threads (0: every core).
    #[arg(long, default_value_t = 0)]
    jobs: usize,
    /// Folder of the table (campaign.csv), the summary (campaign.json) and the plots.
    #[arg(long, default_value = "out/campaign")]
    out: PathBuf,
    /// Draw no plots.
    #[arg(long)]
    no_plots: bool,
}

/// 0 if every run succeeded, 1 if some did not, 2 on an error before or after the runs,
/// 130 when stopped by Ctrl-C (the table then holds the runs that finished).
pub fn main(args: &CampaignArgs) -> ExitCode {
    let error = |message: &dyn std::fmt::Display| {
        eprintln!("tpik campaign: {message}");
        ExitCode::from(2)
    };
    let sweeps: Vec<Sweep> = match args.sweep.iter().map(|s| Sweep::parse(s)).collect() {
        Ok(s) => s,
        Err(e) => return error(&e),
    };
    let seeds = match campaign::parse_seeds(&args.seeds) {
        Ok(s) => s,
        Err(e) => return error(&e),
    };
    let mut overrides = args.set.clone();
    if let Some(d) = args.duration {
        overrides.push(("duration".into(), toml::Value::Float(d)));
    }
    let seeds: Vec<u64> = seeds.collect();
    let jobs = match campaign::plan(&args.scenario, &seeds, &sweeps, &overrides) {
        Ok(j) => j,
        Err(e) => return error(&e),
    };
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        return error(&format!("{}: {e}", args.out.display()));
    }
    let workers = campaign::workers(args.jobs);
    // Ctrl-C: the runs under way stop at their next step, and what finished is written (the
    // handler is in place before the first line: from then on Ctrl-C keeps the table)
    static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    let handler = ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::Relaxed));
    if let Err(e) = handler {
        eprintln!("tpik campaign: no Ctrl-C handler ({e}); Ctrl-C will lose the table");
    }
    println!(
        "tpik campaign: scenario {}, {} runs on {} worker{}",
        args.scenario,
        jobs.len(),
        workers,
        if workers == 1 { "" } else { "s" }
    );
    let bar = ProgressBar::new(jobs.len() as u64);
    let style = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] [{bar:40.cyan/blue}] {pos}/{len} runs, {msg} (eta {eta})",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    let ok = std::sync::atomic::AtomicUsize::new(0);
    let started = Instant::now();
    let rows = campaign::run(
        &jobs,
        &Options {
            workers,
            stop: Some(&STOP),
        },
        &|row, done, _| {
            let n = ok.fetch_add(
                usize::from(row.success),
                std::sync::atomic::Ordering::Relaxed,
            ) + usize::from(row.success);
            bar.set_message(format!("{n} succeeded"));
            bar.set_position(done as u64);
        },
    );
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let swept: Vec<String> = sweeps.iter().map(|s| s.key.clone()).collect();
    let csv = args.out.join("campaign.csv");
    if let Err(e) = std::fs::write(&csv, campaign::to_csv(&rows)) {
        return error(&format!("{}: {e}", csv.display()));
    }
    let summary = campaign::summary_json(&rows, &swept, wall);
    let json = args.out.join("campaign.json");
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    if let Err(e) = std::fs::write(&json, text + "\n") {
        return error(&format!("{}: {e}", json.display()));
    }
    let stopped = STOP.load(std::sync::atomic::Ordering::Relaxed);
    if stopped {
        println!(
            "stopped by Ctrl-C: {} of {} runs in the table (those under way with their error)",
            rows.len(),
            jobs.len()
        );
    }
    let succeeded = rows.iter().filter(|r| r.success).count();
    let failed = rows.iter().filter(|r| r.error.is_some()).count();
    println!(
        "{succeeded} of {} runs succeeded ({:.1} %), {failed} failed to simulate; {wall:.1} s, {:.1} runs per minute",
        rows.len(),
        100.0 * succeeded as f64 / rows.len().max(1) as f64,
        rows.len() as f64 * 60.0 / wall.max(1e-9)
    );
    for key in &swept {
        let rates: Vec<String> = campaign::success_by(&rows, key)
            .iter()
            .map(|(v, s, n)| format!("{v}: {s}/{n}"))
            .collect();
        println!("success by {key}: {}", rates.join(", "));
    }
    for r in rows.iter().filter(|r| r.error.is_some()) {
        println!(
            "run {} (seed {}): {}",
            r.index,
            r.seed,
            r.error.as_deref().unwrap_or("")
        );
    }
    println!("table: {}\nsummary: {}", csv.display(), json.display());
    if !args.no_plots {
        match tpik::plots::campaign(&rows, &swept, &args.out) {
            Ok(paths) => {
                for p in paths {
                    println!("plot: {}", p.display());
                }
            }
            Err(e) => return error(&format!("plots: {e}")),
        }
    }
    if stopped {
        ExitCode::from(130)
    } else if succeeded == rows.len() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
