//! PNG figures of a simulated run, the analogues of the paper's Fig. 3-5.
//!
//! Text is drawn with plotters' `ab_glyph` rasterizer and the DejaVu Sans font that the
//! `dejavu` crate embeds in the binary: no fontconfig, freetype or installed font is needed,
//! so the figures come out the same on a fresh machine, in CI and here.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::register_font;

use tpik_sim::Run;
use tpik_sim::run::TRANSIENT;

/// The file of Fig. 3: every task's activation.
pub const ACTIVATIONS: &str = "fig3_activations.png";
/// The file of Fig. 4: the arm's velocity reference.
pub const QDOT: &str = "fig4_qdot.png";
/// The file of Fig. 5: the manipulability and its bound.
pub const MANIPULABILITY: &str = "fig5_manipulability.png";

/// The zoomed panel of Fig. 4 spans the first this many seconds.
pub const ZOOM: f64 = 5.0;

const SIZE: (u32, u32) = (1400, 800);
const FONT: &str = "sans-serif";

/// The line colours (matplotlib's "tab10").
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Why a figure was not written.
#[derive(Debug, Clone, PartialEq)]
pub enum PlotError {
    /// The run has no samples.
    Empty,
    /// The output folder cannot be made.
    Io {
        /// The folder.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The embedded font does not load.
    Font,
    /// Drawing or encoding a figure failed.
    Draw {
        /// The figure's file.
        path: PathBuf,
        /// plotters' message.
        message: String,
    },
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => write!(f, "the run has no samples to plot"),
            Self::Io { path, message } => write!(f, "{}: {message}", path.display()),
            Self::Font => write!(f, "the embedded DejaVu Sans font does not load"),
            Self::Draw { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}

impl std::error::Error for PlotError {}

/// Registers the embedded font with plotters, once.
fn font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// Writes the three figures into `dir` (made if missing) and returns their paths.
pub fn write_all(run: &Run, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    if run.samples.is_empty() {
        return Err(PlotError::Empty);
    }
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Io {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(vec![
        activations(run, &dir.join(ACTIVATIONS))?,
        qdot(run, &dir.join(QDOT))?,
        manipulability(run, &dir.join(MANIPULABILITY))?,
    ])
}

/// The largest step of a joint velocity reference component between consecutive samples
/// with no new vision estimate between them (rad/s; 0 with fewer than two samples).
pub fn max_step_between_vision_updates(run: &Run) -> f64 {
    qdot_steps(run).max_between
}

/// How the joint velocity reference steps from one controller sample to the next: at the
/// samples that bring a new vision estimate, and between them (rad/s, every component of
/// every step; zeros where there are none).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Steps {
    /// Steps into a sample with a new vision estimate: their number, ...
    pub at_vision: usize,
    /// ... their largest component ...
    pub max_at_vision: f64,
    /// ... and their RMS over steps and components.
    pub rms_at_vision: f64,
    /// Steps into a sample without one: their number, ...
    pub between: usize,
    /// ... their largest component ...
    pub max_between: f64,
    /// ... and their RMS over steps and components.
    pub rms_between: f64,
}

impl Steps {
    /// From the samples in order: whether each brought a new vision estimate, and its joint
    /// velocity reference.
    pub fn of<'a>(samples: impl IntoIterator<Item = (bool, &'a [f64])>) -> Self {
        let mut steps = Self::default();
        let (mut sum_at, mut sum_between) = (0.0, 0.0);
        let (mut n_at, mut n_between) = (0usize, 0usize);
        let mut previous: Option<&[f64]> = None;
        for (vision, qdot) in samples {
            if let Some(p) = previous {
                let (max, sum, n, count) = if vision {
                    (
                        &mut steps.max_at_vision,
                        &mut sum_at,
                        &mut n_at,
                        &mut steps.at_vision,
                    )
                } else {
                    (
                        &mut steps.max_between,
                        &mut sum_between,
                        &mut n_between,
                        &mut steps.between,
                    )
                };
                *count += 1;
                for (a, b) in qdot.iter().zip(p) {
                    let d = a - b;
                    *max = max.max(d.abs());
                    *sum += d * d;
                    *n += 1;
                }
            }
            previous = Some(qdot);
        }
        let rms = |sum: f64, n: usize| if n > 0 { (sum / n as f64).sqrt() } else { 0.0 };
        steps.rms_at_vision = rms(sum_at, n_at);
        steps.rms_between = rms(sum_between, n_between);
        steps
    }
}

/// The steps of a simulated run's joint velocity reference ([`Steps`]).
pub fn qdot_steps(run: &Run) -> Steps {
    Steps::of(
        run.samples
            .iter()
            .map(|s| (s.vision_update, s.qdot_reference.as_slice())),
    )
}

/// Fig. 3: every task's activation over time, one line per task.
pub fn activations(run: &Run, path: &Path) -> Result<PathBuf, PlotError> {
    figure(path, |root| {
        let end = end_time(run);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Task activations, scenario {} (seed {})",
                    run.scenario, run.seed
                ),
                (FONT, 28),
            )
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..end, -0.02..1.05)
            .map_err(draw(path))?;
        mesh(&mut chart, path, "time [s]", "activation")?;
        let activation = |k: usize| {
            run.samples
                .iter()
                .map(move |s| s.activations.get(k).copied().unwrap_or(f64::NAN))
        };
        for (k, name) in run.task_names.iter().enumerate() {
            let series = finite(run.samples.iter().map(|s| s.time).zip(activation(k)));
            let color = COLORS[k % COLORS.len()];
            // Tasks of one level can share an activation all along: the later is dashed,
            // so the earlier shows through.
            let repeats = (0..k).any(|j| activation(j).zip(activation(k)).all(|(a, b)| a == b));
            if repeats {
                chart
                    .draw_series(DashedLineSeries::new(series, 12, 10, color.stroke_width(2)))
                    .map_err(draw(path))?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 8, y)], color.stroke_width(3))
                    });
            } else {
                line(&mut chart, path, series, color, 2, name)?;
            }
        }
        legend(&mut chart, path, SeriesLabelPosition::UpperRight)
    })
}

/// Fig. 4: the arm's joint velocity reference over the run, and over the first [`ZOOM`]
/// seconds with the vision updates marked.
pub fn qdot(run: &Run, path: &Path) -> Result<PathBuf, PlotError> {
    figure(path, |root| {
        let (top, bottom) = root.split_vertically(SIZE.1 / 2);
        let end = end_time(run);
        let zoom = end.min(ZOOM);
        let step = max_step_between_vision_updates(run);
        let panels = [
            (
                top,
                0.0..end,
                format!(
                    "Joint velocity reference (the arm part of y), scenario {}",
                    run.scenario
                ),
            ),
            (
                bottom,
                0.0..zoom,
                format!(
                    "First {zoom:.0} s, vision updates marked (largest step between them {step:.3} rad/s)"
                ),
            ),
        ];
        for (panel, (area, x, caption)) in panels.iter().enumerate() {
            let shown = run
                .samples
                .iter()
                .filter(|s| s.time >= x.start && s.time <= x.end);
            let y = range(shown.flat_map(|s| s.qdot_reference.iter().copied()));
            let mut chart = ChartBuilder::on(area)
                .caption(caption, (FONT, 24))
                .margin(15)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(x.clone(), y.clone())
                .map_err(draw(path))?;
            mesh(&mut chart, path, "time [s]", "dq/dt reference [rad/s]")?;
            if panel == 1 {
                let grey = BLACK.mix(0.45);
                let updates = run
                    .samples
                    .iter()
                    .filter(|s| s.vision_update && s.time <= x.end);
                for (n, s) in updates.enumerate() {
                    let bar =
                        LineSeries::new([(s.time, y.start), (s.time, y.end)], grey.stroke_width(1));
                    let drawn = chart.draw_series(bar).map_err(draw(path))?;
                    if n == 0 {
                        drawn.label("vision update").legend(move |(x, y)| {
                            PathElement::new([(x, y), (x + 20, y)], grey.stroke_width(2))
                        });
                    }
                }
            }
            for (j, name) in run.joint_names.iter().enumerate() {
                let series = finite(
                    run.samples
                        .iter()
                        .filter(|s| s.time <= x.end)
                        .map(|s| (s.time, s.qdot_reference.get(j).copied().unwrap_or(f64::NAN))),
                );
                line(&mut chart, path, series, COLORS[j % COLORS.len()], 2, name)?;
            }
            legend(&mut chart, path, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    })
}

/// Fig. 5: the manipulability over time and the stack's bound μ_min.
pub fn manipulability(run: &Run, path: &Path) -> Result<PathBuf, PlotError> {
    figure(path, |root| {
        let end = end_time(run);
        let values = run.samples.iter().map(|s| s.manipulability);
        let y = range(values.chain(run.manipulability_bound).chain([0.0]));
        let caption = match run.manipulability_bound {
            Some(_) => format!("Manipulability μ and its bound, scenario {}", run.scenario),
            None => format!(
                "Manipulability μ, scenario {} (the stack has no manipulability task)",
                run.scenario
            ),
        };
        let mut chart = whole(root, path, caption, 0.0..end, y.clone())?;
        mesh(&mut chart, path, "time [s]", "μ")?;
        let shade = RGBColor(120, 120, 120).mix(0.15);
        let transient = Rectangle::new(
            [(0.0, y.start), (TRANSIENT.min(end), y.end)],
            shade.filled(),
        );
        chart
            .draw_series([transient])
            .map_err(draw(path))?
            .label(format!(
                "initial transient, not judged (first {TRANSIENT:.0} s)"
            ))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], shade.filled()));
        if let Some(bound) = run.manipulability_bound {
            let label = format!("μ_min = {bound}");
            line(
                &mut chart,
                path,
                vec![(0.0, bound), (end, bound)],
                RED,
                2,
                &label,
            )?;
        }
        let series = finite(run.samples.iter().map(|s| (s.time, s.manipulability)));
        line(&mut chart, path, series, COLORS[0], 2, "μ")?;
        legend(&mut chart, path, SeriesLabelPosition::LowerRight)
    })
}

type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart filling the figure: its caption, the standard margins and label areas, `x` × `y`.
fn whole<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    path: &Path,
    caption: impl AsRef<str>,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart<'a, 'b>, PlotError> {
    ChartBuilder::on(root)
        .caption(caption.as_ref(), (FONT, 28))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x, y)
        .map_err(draw(path))
}

/// Filled circles of `radius` at `points`.
fn dots(
    chart: &mut Chart<'_, '_>,
    path: &Path,
    points: &[(f64, f64)],
    radius: i32,
) -> Result<(), PlotError> {
    chart
        .draw_series(
            points
                .iter()
                .map(|p| Circle::new(*p, radius, COLORS[0].filled())),
        )
        .map_err(draw(path))?;
    Ok(())
}

/// Draws one figure on a white canvas at `path` and writes it.
fn figure(
    path: &Path,
    body: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<PathBuf, PlotError> {
    font()?;
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(draw(path))?;
    body(&root)?;
    root.present().map_err(draw(path))?;
    Ok(path.to_path_buf())
}

/// Maps a plotters error to [`PlotError::Draw`] for `path`.
fn draw<E: fmt::Display>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn mesh(chart: &mut Chart<'_, '_>, path: &Path, x: &str, y: &str) -> Result<(), PlotError> {
    chart
        .configure_mesh()
        .x_desc(x)
        .y_desc(y)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(243, 243, 243))
        .draw()
        .map_err(draw(path))
}

fn line(
    chart: &mut Chart<'_, '_>,
    path: &Path,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    width: u32,
    label: &str,
) -> Result<(), PlotError> {
    chart
        .draw_series(LineSeries::new(points, color.stroke_width(width)))
        .map_err(draw(path))?
        .label(label)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(3)));
    Ok(())
}

fn legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    path: &Path,
    position: SeriesLabelPosition,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(draw(path))
}

/// The run's last sample time, at least a little above 0.
fn end_time(run: &Run) -> f64 {
    let t = run.samples.last().map_or(0.0, |s| s.time);
    if t.is_finite() && t > 0.01 { t } else { 1.0 }
}

/// The finite points only (plotters draws NaN badly).
fn finite(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    points
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

/// A padded axis range over the finite values (0..1 without any).
fn range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !(lo <= hi) {
        return 0.0..1.0;
    }
    let pad = if hi - lo > 1e-12 {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1e-3)
    };
    (lo - pad)..(hi + pad)
}

/// The campaign figures' files.
pub const CAMPAIGN_GOAL_TIMES: &str = "campaign_goal_times.png";
/// Worst joint margin per run.
pub const CAMPAIGN_MARGINS: &str = "campaign_margins.png";

/// A campaign's figures into `dir` (made if missing): the success rate against each swept
/// key (`campaign_success_<key>.png`), the ECDF of the goal times, the worst joint margin
/// of every run.
pub fn campaign(
    rows: &[tpik_sim::campaign::Row],
    swept: &[String],
    dir: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    if rows.is_empty() {
        return Err(PlotError::Empty);
    }
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Io {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut written = Vec::new();
    for key in swept {
        let name: String = key
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let path = dir.join(format!("campaign_success_{name}.png"));
        written.push(success_rate(rows, key, &path)?);
    }
    written.push(goal_times(rows, &dir.join(CAMPAIGN_GOAL_TIMES))?);
    written.push(margins(rows, &dir.join(CAMPAIGN_MARGINS))?);
    Ok(written)
}

/// The success rate per value of `key` (values that are not numbers: in order, 0, 1, ...).
fn success_rate(
    rows: &[tpik_sim::campaign::Row],
    key: &str,
    path: &Path,
) -> Result<PathBuf, PlotError> {
    let rates = tpik_sim::campaign::success_by(rows, key);
    let numeric = rates.iter().all(|(v, _, _)| v.parse::<f64>().is_ok());
    let points: Vec<(f64, f64)> = rates
        .iter()
        .enumerate()
        .map(|(i, (v, ok, n))| {
            let x = if numeric {
                v.parse().unwrap_or(i as f64)
            } else {
                i as f64
            };
            (x, *ok as f64 / (*n).max(1) as f64)
        })
        .collect();
    figure(path, |root| {
        let x = range(points.iter().map(|p| p.0));
        let caption = format!("Success rate against {key} ({} runs)", rows.len());
        let mut chart = whole(root, path, caption, x, -0.02..1.02)?;
        let desc = if numeric {
            key.to_string()
        } else {
            let names: Vec<&str> = rates.iter().map(|(v, _, _)| v.as_str()).collect();
            format!("{key}: {}", names.join(", "))
        };
        mesh(&mut chart, path, &desc, "success rate")?;
        line(
            &mut chart,
            path,
            points.clone(),
            COLORS[0],
            2,
            "success rate",
        )?;
        dots(&mut chart, path, &points, 5)
    })
}

/// The empirical distribution of the goal times of the runs that reached their goal.
fn goal_times(rows: &[tpik_sim::campaign::Row], path: &Path) -> Result<PathBuf, PlotError> {
    let mut times: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.goal_time)
        .filter(|t| t.is_finite())
        .collect();
    times.sort_by(f64::total_cmp);
    let n = rows.len() as f64;
    let mut points = vec![(times.first().copied().unwrap_or(0.0), 0.0)];
    for (i, t) in times.iter().enumerate() {
        points.push((*t, i as f64 / n));
        points.push((*t, (i + 1) as f64 / n));
    }
    figure(path, |root| {
        let x = range(times.iter().copied());
        let caption = format!(
            "Goal times: {} of {} runs reached their goal",
            times.len(),
            rows.len()
        );
        let mut chart = whole(root, path, caption, x, -0.02..1.02)?;
        mesh(
            &mut chart,
            path,
            "goal reached at [s]",
            "fraction of all runs",
        )?;
        line(&mut chart, path, points, COLORS[0], 2, "ECDF")?;
        Ok(())
    })
}

/// Every run's smallest joint-limit margin, by run.
fn margins(rows: &[tpik_sim::campaign::Row], path: &Path) -> Result<PathBuf, PlotError> {
    let points: Vec<(f64, f64)> = finite(rows.iter().map(|r| (r.index as f64, r.min_joint_margin)));
    figure(path, |root| {
        let x = range(rows.iter().map(|r| r.index as f64));
        let y = range(points.iter().map(|p| p.1).chain([0.0]));
        let caption = "Worst joint-limit margin of each run";
        let mut chart = whole(root, path, caption, x.clone(), y)?;
        mesh(&mut chart, path, "run", "min joint margin [rad]")?;
        line(
            &mut chart,
            path,
            vec![(x.start, 0.0), (x.end, 0.0)],
            RED,
            1,
            "limit",
        )?;
        dots(&mut chart, path, &points, 4)
    })
}
