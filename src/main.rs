//! The main job: for now, solve the demo hierarchy of the authors' shape (13 DOF, levels of
//! 7, 1, 2 and 6 rows, then the least-priority level) with both forms of the recursion and
//! print `y` and each level's diagnostics. Later issues make it the simulated TRIDENT mission.

use std::process::ExitCode;
use std::time::Instant;

use tpik::core::{LevelReport, Params, Solver};
use tpik::demo::{DOF, Demo};

const NAMES: [&str; 5] = [
    "joint limits",
    "manipulability",
    "camera",
    "end-effector pose",
    "least priority",
];

fn print_reports(reports: &[LevelReport<f64>]) {
    println!(
        "  {:<18} {:>4} {:>6} {:>8} {:>10} {:>10} {:>10} {:>4} {:>5} {:>9} {:>6}",
        "level",
        "rows",
        "active",
        "max α",
        "requested",
        "achieved",
        "residual",
        "rank",
        "reg.",
        "max p",
        "eigen"
    );
    for (r, name) in reports.iter().zip(NAMES) {
        println!(
            "  {:<18} {:>4} {:>6} {:>8.3} {:>10.4} {:>10.4} {:>10.2e} {:>4} {:>5} {:>9.2e} {:>6}",
            name,
            r.rows,
            r.active_rows,
            r.max_activation,
            r.requested,
            r.achieved,
            r.residual,
            r.rank,
            r.regularized,
            r.max_penalty,
            if r.eigen_fallback { "yes" } else { "no" }
        );
    }
}

fn run() -> tpik::core::Result<()> {
    println!("tpik: task-priority solve of a 13-DOF I-AUV hierarchy (y = [q̇ (7); v (6)])\n");
    for (case, demo) in [
        ("mid-approach", Demo::<f64>::new()),
        (
            "every activation in its transition band",
            Demo::<f64>::transitional(),
        ),
    ] {
        for (name, params) in [
            (
                "iCAT (λ = 1e-3, threshold = 1e-4, η = 1)",
                Params::icat(1e-3, 1e-4, 1.0)?,
            ),
            (
                "the paper's form (λ = 1e-3, threshold = 1e-4)",
                Params::paper(1e-3, 1e-4)?,
            ),
        ] {
            let mut solver = Solver::<f64, DOF>::new(params);
            let y = demo.solve(&mut solver)?;
            let runs = 20_000;
            let start = Instant::now();
            for _ in 0..runs {
                std::hint::black_box(demo.solve(&mut solver)?);
            }
            let per = start.elapsed().as_secs_f64() / runs as f64 * 1e6;
            println!(
                "{case}, {name}: {per:.2} µs per solve (mean of {runs}; see benches/ for medians)"
            );
            println!("  q̇ = {:8.4?}", &y.as_slice()[..7]);
            println!("  v  = {:8.4?}", &y.as_slice()[7..]);
            print_reports(solver.reports());
            println!();
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tpik: {e}");
            ExitCode::FAILURE
        }
    }
}
