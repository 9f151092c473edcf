//! Monte Carlo campaigns: many runs of a scenario (seeds × swept fields × fixed overrides)
//! on every core, one [`Row`] per run.
//!
//! A run depends only on its scenario, seed and overrides, never on which worker took it or
//! when: the rows come back in the plan's order and are the same, but for their wall time,
//! with one worker or many. A run that fails to simulate (a diverging state, a bad value
//! that only the simulator sees) is a row with its error; it never stops the campaign.
//!
//! ```no_run
//! use tpik_sim::campaign::{self, Options, Sweep};
//! let sweep = Sweep::parse("current.mean.0=0.0:0.3:4").unwrap();
//! let seeds: Vec<u64> = (0..8).collect();
//! let jobs = campaign::plan("trident", &seeds, &[sweep], &[]).unwrap();
//! let rows = campaign::run(&jobs, &Options::default(), &|_, _, _| {});
//! let ok = rows.iter().filter(|r| r.success).count();
//! println!("{ok} of {} grasped", rows.len());
//! ```

use std::fmt;
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use crate::scenario::Scenario;
use crate::simulation::Simulation;

/// One swept scenario field and the values it takes.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// The dotted field path, as for an override (`current.mean.0`: an array's element by
    /// its index).
    pub key: String,
    /// Its values, in order.
    pub values: Vec<toml::Value>,
}

impl Sweep {
    /// `KEY=START:STOP:COUNT` (`COUNT ≥ 2` evenly spaced numbers, both ends included; `COUNT`
    /// 1 is `START`) or `KEY=V1,V2,...` (each a TOML value, else a string).
    pub fn parse(spec: &str) -> Result<Self, CampaignError> {
        let bad = |message: String| CampaignError::Sweep {
            spec: spec.to_string(),
            message,
        };
        let (key, values) = spec
            .split_once('=')
            .ok_or_else(|| bad("expected KEY=START:STOP:COUNT or KEY=V1,V2,...".into()))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(bad(format!("`{key}` is not a dotted field path")));
        }
        let values = values.trim();
        if values.is_empty() {
            return Err(bad("no values".into()));
        }
        let parts: Vec<&str> = values.split(':').map(str::trim).collect();
        let values = if parts.len() == 3 {
            let number = |s: &str, what: &str| {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(format!("{what} `{s}` is not a finite number")))
            };
            let (start, stop) = (number(parts[0], "START")?, number(parts[1], "STOP")?);
            let count: usize = parts[2]
                .parse()
                .ok()
                .filter(|c| (1..=1_000_000).contains(c))
                .ok_or_else(|| bad(format!("COUNT `{}` is not in 1..=1000000", parts[2])))?;
            (0..count)
                .map(|i| {
                    let t = if count == 1 {
                        0.0
                    } else {
                        i as f64 / (count - 1) as f64
                    };
                    toml::Value::Float(if i + 1 == count && count > 1 {
                        stop
                    } else {
                        tidy(start + (stop - start) * t)
                    })
                })
                .collect()
        } else if parts.len() == 1 {
            values
                .split(',')
                .map(str::trim)
                .map(|v| {
                    if v.is_empty() {
                        Err(bad("an empty value in the list".into()))
                    } else {
                        Ok(v.parse::<toml::Value>()
                            .unwrap_or_else(|_| toml::Value::String(v.to_string())))
                    }
                })
                .collect::<Result<_, _>>()?
        } else {
            return Err(bad(format!(
                "`{values}`: a range is START:STOP:COUNT (three numbers)"
            )));
        };
        Ok(Self {
            key: key.to_string(),
            values,
        })
    }
}

/// `v` to 12 significant digits: `0.0:0.6:7` gives 0.1, not 0.09999999999999999.
fn tidy(v: f64) -> f64 {
    format!("{v:.11e}").parse().unwrap_or(v)
}

/// One run of a campaign.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// Built-in scenario name or scenario file.
    pub scenario: String,
    /// Its seed (overrides the scenario's `seed`).
    pub seed: u64,
    /// Field overrides, applied in order before the seed: the fixed ones, then one value of
    /// every sweep.
    pub overrides: Vec<(String, toml::Value)>,
}

impl Job {
    fn fields(&self) -> Result<Vec<(String, toml::Value)>, String> {
        let seed = i64::try_from(self.seed)
            .map_err(|_| format!("seed {} is above {}", self.seed, i64::MAX))?;
        let mut all = self.overrides.clone();
        all.push(("seed".into(), toml::Value::Integer(seed)));
        Ok(all)
    }
}

/// What is wrong with a campaign before any run starts.
#[derive(Clone, Debug, PartialEq)]
pub enum CampaignError {
    /// A sweep specification.
    Sweep {
        /// The specification as given.
        spec: String,
        /// What is wrong.
        message: String,
    },
    /// The seeds.
    Seeds(String),
    /// The scenario, or a value a sweep or override gives one of its fields.
    Scenario {
        /// Which override or sweep value, if one (e.g. `current.mean.0 = 0.3`).
        value: Option<String>,
        /// The scenario's error.
        message: String,
    },
}

impl fmt::Display for CampaignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Sweep { spec, message } => write!(f, "sweep `{spec}`: {message}"),
            Self::Seeds(m) => write!(f, "seeds: {m}"),
            Self::Scenario {
                value: Some(v),
                message,
            } => write!(f, "{v}: {message}"),
            Self::Scenario {
                value: None,
                message,
            } => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for CampaignError {}

/// Reads `A..B` (B excluded), `A..=B`, or one seed `A`.
pub fn parse_seeds(spec: &str) -> Result<Range<u64>, CampaignError> {
    let bad = |m: &str| CampaignError::Seeds(format!("`{spec}`: {m}"));
    let number = |s: &str| {
        s.trim()
            .parse::<u64>()
            .map_err(|_| bad("expected A..B, A..=B or one seed, A and B whole numbers"))
    };
    let range = if let Some((a, b)) = spec.split_once("..=") {
        let (a, b) = (number(a)?, number(b)?);
        a..b.checked_add(1)
            .ok_or_else(|| bad("the last seed is too large"))?
    } else if let Some((a, b)) = spec.split_once("..") {
        number(a)?..number(b)?
    } else {
        let a = number(spec)?;
        a..a + 1
    };
    if range.is_empty() {
        return Err(bad("no seeds in that range"));
    }
    Ok(range)
}

/// The runs of a campaign: every combination of the sweeps' values (the first sweep varies
/// slowest) for every seed (fastest), each with `overrides` first. Every override and every
/// sweep value is checked against the scenario before anything runs.
pub fn plan(
    scenario: &str,
    seeds: &[u64],
    sweeps: &[Sweep],
    overrides: &[(String, toml::Value)],
) -> Result<Vec<Job>, CampaignError> {
    if seeds.is_empty() {
        return Err(CampaignError::Seeds("no seeds".into()));
    }
    // every run's seed is its own: a `seed` override or sweep would be silently replaced
    if let Some(k) = overrides
        .iter()
        .map(|(k, _)| k)
        .chain(sweeps.iter().map(|s| &s.key))
        .find(|k| k.as_str() == "seed")
    {
        return Err(CampaignError::Seeds(format!(
            "`{k}` is set by the campaign's seeds, not by an override or a sweep"
        )));
    }
    let check = |fields: &[(String, toml::Value)], value: Option<String>| {
        Scenario::load(scenario, fields)
            .map(|_| ())
            .map_err(|e| CampaignError::Scenario {
                value,
                message: e.to_string().trim_end().to_string(),
            })
    };
    check(overrides, None)?;
    for s in sweeps {
        if s.values.is_empty() {
            return Err(CampaignError::Sweep {
                spec: s.key.clone(),
                message: "no values".into(),
            });
        }
        for v in &s.values {
            let mut fields = overrides.to_vec();
            fields.push((s.key.clone(), v.clone()));
            check(&fields, Some(format!("sweep {} = {v}", s.key)))?;
        }
    }
    let combinations: usize = sweeps.iter().map(|s| s.values.len()).product();
    let total = combinations
        .checked_mul(seeds.len())
        .filter(|n| *n <= 10_000_000)
        .ok_or_else(|| CampaignError::Seeds("more than 10 000 000 runs".into()))?;
    let mut jobs = Vec::with_capacity(total);
    for c in 0..combinations {
        let mut fields = overrides.to_vec();
        let mut rest = c;
        let mut chosen = Vec::with_capacity(sweeps.len());
        for s in sweeps.iter().rev() {
            chosen.push((s.key.clone(), s.values[rest % s.values.len()].clone()));
            rest /= s.values.len();
        }
        fields.extend(chosen.into_iter().rev());
        for &seed in seeds {
            jobs.push(Job {
                scenario: scenario.to_string(),
                seed,
                overrides: fields.clone(),
            });
        }
    }
    Ok(jobs)
}

/// What one run came to (a failed run: the figures of what it simulated, and its error).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The run's place in the plan.
    pub index: usize,
    /// The scenario as named in the job.
    pub scenario: String,
    /// The seed.
    pub seed: u64,
    /// Every override of the run, the value as TOML text.
    pub overrides: Vec<(String, String)>,
    /// The scenario's goal met ([`crate::Summary::success`]); false for a failed run.
    pub success: bool,
    /// When the goal was reached to stay (grasp or arrival, s).
    pub goal_time: Option<f64>,
    /// The smallest distance of a joint to its limits (rad or m).
    pub min_joint_margin: f64,
    /// The smallest manipulability after the initial transient (NaN without one).
    pub min_manipulability: f64,
    /// The largest step of the joint-velocity reference (rad/s).
    pub max_qdot_step: f64,
    /// The goal frame's last position error (m).
    pub final_error: f64,
    /// With a payload, the largest closure violation (m).
    pub max_closure: Option<f64>,
    /// Simulated time (s).
    pub simulated: f64,
    /// Wall-clock time of the run (s): the only field that differs between repeats.
    pub wall_time: f64,
    /// Why the run failed to simulate (`None`: it ran to its end).
    pub error: Option<String>,
}

impl Row {
    /// The row with its wall time zeroed: what a repeat of the campaign must reproduce.
    pub fn without_timing(&self) -> Self {
        Self {
            wall_time: 0.0,
            ..self.clone()
        }
    }
}

/// How a campaign runs.
#[derive(Debug, Default)]
pub struct Options<'a> {
    /// Worker threads (0: every core).
    pub workers: usize,
    /// Set to stop: runs under way stop at their next physics step with an error row, and no
    /// new run starts (the rows returned are those that finished, in plan order).
    pub stop: Option<&'a AtomicBool>,
}

/// The worker threads for a request of `requested` (0: every core).
pub fn workers(requested: usize) -> usize {
    match requested {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
}

/// Runs `jobs` on `options.workers` threads; `progress(row, done, total)` is called from the
/// workers after each run. Returns one row per job in plan order (fewer when stopped).
pub fn run(
    jobs: &[Job],
    options: &Options<'_>,
    progress: &(dyn Fn(&Row, usize, usize) + Sync),
) -> Vec<Row> {
    let never = AtomicBool::new(false);
    let stop = options.stop.unwrap_or(&never);
    let workers = workers(options.workers).min(jobs.len()).max(1);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let rows: Mutex<Vec<Row>> = Mutex::new(Vec::with_capacity(jobs.len()));
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                loop {
                    if stop.load(Ordering::Relaxed) {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { return };
                    let row = run_one(i, job, stop);
                    let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                    progress(&row, n, jobs.len());
                    rows.lock().unwrap_or_else(|e| e.into_inner()).push(row);
                }
            });
        }
    });
    let mut rows = rows.into_inner().unwrap_or_else(|e| e.into_inner());
    rows.sort_by_key(|r| r.index);
    rows
}

/// One job, every failure (a setup error, a run's error, a panic) turned into its row.
pub fn run_one(index: usize, job: &Job, stop: &AtomicBool) -> Row {
    let started = Instant::now();
    let mut row = Row {
        index,
        scenario: job.scenario.clone(),
        seed: job.seed,
        overrides: job
            .overrides
            .iter()
            .map(|(k, v)| (k.clone(), text(v)))
            .collect(),
        success: false,
        goal_time: None,
        min_joint_margin: f64::NAN,
        min_manipulability: f64::NAN,
        max_qdot_step: f64::NAN,
        final_error: f64::NAN,
        max_closure: None,
        simulated: 0.0,
        wall_time: 0.0,
        error: None,
    };
    let result = catch_unwind(AssertUnwindSafe(|| {
        let fields = job.fields()?;
        let scenario = Scenario::load(&job.scenario, &fields).map_err(|e| e.to_string())?;
        let sim = Simulation::new(scenario).map_err(|e| e.to_string())?;
        Ok::<_, String>(sim.run_until(None, &mut |_| {}, stop))
    }));
    match result {
        Ok(Ok(outcome)) => {
            let (run, error) = match outcome {
                Ok(run) => (run, None),
                Err((e, partial)) => (*partial, Some(e.to_string())),
            };
            let s = &run.summary;
            row.success = s.success && error.is_none();
            row.goal_time = run.grasped_at;
            row.min_joint_margin = s.min_joint_margin;
            row.min_manipulability = s.min_manipulability;
            row.max_qdot_step = s.max_qdot_step;
            row.final_error = s.final_error;
            row.max_closure = s.max_closure_position;
            row.simulated = run.simulated;
            row.error = error;
        }
        Ok(Err(message)) => row.error = Some(message),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".into());
            row.error = Some(format!("the run panicked: {what}"));
        }
    }
    row.error = row.error.map(|e| e.trim_end().to_string());
    row.wall_time = started.elapsed().as_secs_f64();
    row
}

/// The override keys of `rows`, in first-seen order (the CSV's middle columns).
pub fn override_keys(rows: &[Row]) -> Vec<String> {
    let mut keys: Vec<String> = Vec::new();
    for r in rows {
        for (k, _) in &r.overrides {
            if !keys.contains(k) {
                keys.push(k.clone());
            }
        }
    }
    keys
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A number as its shortest round-trip text, with an exponent when large or small
/// (`1e300`, not 301 digits); empty when not finite.
fn number(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        String::new()
    }
}

/// An override's value as TOML text, floats as [`number`]s.
fn text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) if f.is_finite() => number(*f),
        toml::Value::Array(a) => {
            let items: Vec<String> = a.iter().map(text).collect();
            format!("[{}]", items.join(", "))
        }
        other => other.to_string(),
    }
}

/// The rows as CSV: `index, scenario, seed`, one column per override key, then the
/// figures, `wall_time` and `error` (empty cells for what a row does not have).
pub fn to_csv(rows: &[Row]) -> String {
    let keys = override_keys(rows);
    let mut out = String::from("index,scenario,seed");
    for k in &keys {
        out.push(',');
        out.push_str(&csv_field(k));
    }
    out.push_str(
        ",success,goal_time,min_joint_margin,min_manipulability,max_qdot_step,final_error,\
         max_closure,simulated,wall_time,error\n",
    );
    for r in rows {
        let mut cells = vec![
            r.index.to_string(),
            csv_field(&r.scenario),
            r.seed.to_string(),
        ];
        for k in &keys {
            let v = r.overrides.iter().rev().find(|(key, _)| key == k);
            cells.push(v.map_or(String::new(), |(_, v)| csv_field(v)));
        }
        cells.extend([
            r.success.to_string(),
            r.goal_time.map_or(String::new(), number),
            number(r.min_joint_margin),
            number(r.min_manipulability),
            number(r.max_qdot_step),
            number(r.final_error),
            r.max_closure.map_or(String::new(), number),
            number(r.simulated),
            number(r.wall_time),
            r.error.as_deref().map_or(String::new(), csv_field),
        ]);
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// Success rate (and count) per value of one override key.
pub fn success_by(rows: &[Row], key: &str) -> Vec<(String, usize, usize)> {
    let mut out: Vec<(String, usize, usize)> = Vec::new();
    for r in rows {
        let Some((_, v)) = r.overrides.iter().rev().find(|(k, _)| k == key) else {
            continue;
        };
        let i = match out.iter().position(|(x, _, _)| x == v) {
            Some(i) => i,
            None => {
                out.push((v.clone(), 0, 0));
                out.len() - 1
            }
        };
        out[i].1 += usize::from(r.success);
        out[i].2 += 1;
    }
    out
}

/// The campaign's summary: counts, the goal times' quantiles, the worst margins, and the
/// success rate per value of every key in `swept`.
pub fn summary_json(rows: &[Row], swept: &[String], wall_time: f64) -> serde_json::Value {
    let n = rows.len();
    let ok = rows.iter().filter(|r| r.success).count();
    let failed: Vec<serde_json::Value> = rows
        .iter()
        .filter(|r| r.error.is_some())
        .map(|r| serde_json::json!({"index": r.index, "seed": r.seed, "error": r.error}))
        .collect();
    let mut times: Vec<f64> = rows.iter().filter_map(|r| r.goal_time).collect();
    times.sort_by(f64::total_cmp);
    let quantile = |q: f64| -> Option<f64> {
        (!times.is_empty()).then(|| times[((times.len() - 1) as f64 * q).round() as usize])
    };
    let finite_min = |f: fn(&Row) -> f64| {
        rows.iter()
            .map(f)
            .filter(|v| v.is_finite())
            .min_by(f64::total_cmp)
    };
    let by: serde_json::Map<String, serde_json::Value> = swept
        .iter()
        .map(|k| {
            let rates: Vec<serde_json::Value> = success_by(rows, k)
                .into_iter()
                .map(|(v, s, t)| {
                    serde_json::json!({"value": v, "runs": t, "successes": s,
                        "success_rate": s as f64 / t.max(1) as f64})
                })
                .collect();
            (k.clone(), serde_json::Value::Array(rates))
        })
        .collect();
    serde_json::json!({
        "runs": n,
        "successes": ok,
        "success_rate": if n == 0 { 0.0 } else { ok as f64 / n as f64 },
        "failed_to_simulate": failed,
        "goal_time": {"min": quantile(0.0), "median": quantile(0.5), "p90": quantile(0.9),
            "max": quantile(1.0)},
        "min_joint_margin": finite_min(|r| r.min_joint_margin),
        "min_manipulability": finite_min(|r| r.min_manipulability),
        "max_qdot_step": rows.iter().map(|r| r.max_qdot_step).filter(|v| v.is_finite())
            .max_by(f64::total_cmp),
        "success_by": by,
        "wall_time": wall_time,
        "runs_per_minute": if wall_time > 0.0 { n as f64 * 60.0 / wall_time } else { 0.0 },
    })
}
