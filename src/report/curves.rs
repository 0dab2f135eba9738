//! Learning curves in the spirit of the study's figures 6.1-6.4: score against episode and
//! against env steps (a step function sampled on a common grid), one line per algorithm (mean
//! over seeds of the rolling-10 return) with a 95% bootstrap band of that mean (seeded: the
//! same runs draw the same band) while every seed has data, and with several seeds each seed's
//! own thin line over its whole run, so that a group is drawn over its whole budget; the 300
//! line marked. Under the study's protocol the pretraining phase is drawn greyed left of 0
//! (each seed's ending at 0), the measured phase from 0 on. Drawn with plotters as SVG; the PNG
//! is that SVG rasterised (resvg), so both show the same picture.

use std::path::{Path, PathBuf};

use super::error::ReportError;

type Result<T> = std::result::Result<T, ReportError>;
use plotters::prelude::*;

use super::data::RunData;
use super::statistics;
use super::summary::Summary;
use crate::agent::csv::EvalRow;
use crate::agent::Algo;
use crate::rng::Pcg64;

/// Bootstrap resamples per point of a band (a curve has hundreds of points).
const BAND_RESAMPLES: usize = 400;

const WIDTH: u32 = 1400;
const HEIGHT: u32 = 520;

fn color(algo: Algo) -> RGBColor {
    let (r, g, b) = algo.info().colour;
    RGBColor(r, g, b)
}

/// Per group: x values and (mean, low, high) of the rolling-10 return over seeds.
pub(super) struct Curve {
    /// The group's name in the legend (`TD3`, `TD3 tau=0.01`).
    label: String,
    col: RGBColor,
    /// A pretraining phase, drawn greyed.
    greyed: bool,
    /// The mean and band, while every seed has data.
    pub(super) points: Vec<(f64, f64, f64, f64)>,
    /// With several seeds, each seed's own rolling-10 return over its whole run (thin lines),
    /// so that a seed that ran longer than the others is drawn to its end.
    pub(super) seeds: Vec<Vec<(f64, f64)>>,
    /// Deterministic evaluations (x, mean return).
    pub(super) evals: Vec<(f64, f64)>,
}

/// Evaluations where every seed has one at the same episode: (x, mean over seeds).
fn common_evals(runs: &[&RunData], x: impl Fn(&EvalRow) -> f64) -> Vec<(f64, f64)> {
    let Some(first) = runs.first() else {
        return Vec::new();
    };
    first
        .evals
        .iter()
        .enumerate()
        .filter_map(|(i, e)| {
            let all: Vec<f64> = runs
                .iter()
                .filter_map(|r| {
                    r.evals
                        .get(i)
                        .filter(|o| o.episode == e.episode)
                        .map(|o| o.mean)
                })
                .collect();
            (all.len() == runs.len()).then(|| (x(e), all.iter().sum::<f64>() / all.len() as f64))
        })
        .collect()
}

fn rolling(values: &[f64], n: usize) -> Vec<f64> {
    (0..values.len())
        .map(|i| {
            let tail = &values[(i + 1).saturating_sub(n)..=i];
            tail.iter().sum::<f64>() / tail.len() as f64
        })
        .collect()
}

fn rolling_returns(run: &RunData) -> Vec<f64> {
    rolling(&run.episodes.iter().map(|e| e.ret).collect::<Vec<_>>(), 10)
}

/// The mean over seeds and its 95% bootstrap interval (none for one seed).
fn band(values: &[f64], rng: &mut Pcg64) -> (f64, f64, f64) {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let (low, high) =
        statistics::mean_interval(values, rng, BAND_RESAMPLES).unwrap_or((mean, mean));
    (mean, low, high)
}

/// Each curve's own bootstrap stream.
fn band_rng(algo: Algo, panel: u64, greyed: bool) -> Pcg64 {
    let algo = algo.info().stream;
    statistics::generator(0xC0_0000 + algo * 16 + panel * 2 + u64::from(greyed))
}

/// Where a phase starts on the x axis: pretraining ends at 0, the measured phase starts there.
#[derive(Clone, Copy)]
pub(super) struct Phase {
    pub(super) greyed: bool,
}

/// A sweep's groups: distinct colours (matplotlib's tab10), in the report's order.
const PALETTE: [RGBColor; 10] = [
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

/// Each seed's evaluations at its own x (`x` of the seed's index and the row).
fn own_evals(runs: &[&RunData], x: impl Fn(usize, &EvalRow) -> f64) -> Vec<(f64, f64)> {
    runs.iter()
        .enumerate()
        .flat_map(|(k, r)| r.evals.iter().map(move |e| (k, e)))
        .map(|(k, e)| (x(k, e), e.mean))
        .collect()
}

pub(super) fn by_episode(algo: Algo, runs: &[&RunData], phase: Phase) -> Curve {
    let mut rng = band_rng(algo, 0, phase.greyed);
    let series: Vec<Vec<f64>> = runs.iter().map(|r| rolling_returns(r)).collect();
    // The band ends where the shortest seed ends (a stop rule can end seeds early); a
    // pretraining phase is aligned at its end, so every seed's pretraining ends at 0.
    let common = series.iter().map(Vec::len).min().unwrap_or(0);
    let shift = |len: usize| {
        if phase.greyed {
            -(len as f64)
        } else {
            0.0
        }
    };
    let points = (0..common)
        .map(|k| {
            let column: Vec<f64> = series
                .iter()
                .map(|s| {
                    if phase.greyed {
                        s[s.len() - common + k]
                    } else {
                        s[k]
                    }
                })
                .collect();
            let (m, lo, hi) = band(&column, &mut rng);
            ((k + 1) as f64 + shift(common), m, lo, hi)
        })
        .collect();
    let seeds = if series.len() > 1 {
        series
            .iter()
            .map(|s| {
                s.iter()
                    .enumerate()
                    .map(|(i, &v)| ((i + 1) as f64 + shift(s.len()), v))
                    .collect()
            })
            .collect()
    } else {
        Vec::new()
    };
    let evals = if phase.greyed {
        own_evals(runs, |k, e| e.episode as f64 + shift(series[k].len()))
    } else {
        common_evals(runs, |e| e.episode as f64)
    };
    Curve {
        label: String::new(),
        col: color(algo),
        greyed: phase.greyed,
        points,
        seeds,
        evals,
    }
}

/// The rolling-10 return as a step function of env steps, sampled on a common grid over the
/// longest seed's steps: the mean and band while every seed has data (up to where the
/// shortest seed ends; a pretraining phase aligned at its end), each seed's own step line over
/// its whole run, and each seed's evaluations at its own env steps.
pub(super) fn by_steps(algo: Algo, runs: &[&RunData], phase: Phase) -> Curve {
    let mut rng = band_rng(algo, 1, phase.greyed);
    let common_steps = runs.iter().map(|r| r.env_steps()).min().unwrap_or(0) as f64;
    let max_steps = runs.iter().map(|r| r.env_steps()).max().unwrap_or(0) as f64;
    let shift = |r: &RunData| {
        if phase.greyed {
            -(r.env_steps() as f64)
        } else {
            0.0
        }
    };
    // Per seed: the env steps at each episode's end (shifted) and the rolling-10 return.
    let series: Vec<(Vec<f64>, Vec<f64>)> = runs
        .iter()
        .map(|r| {
            let steps = r
                .episodes
                .iter()
                .map(|e| e.env_steps as f64 + shift(r))
                .collect();
            (steps, rolling_returns(r))
        })
        .collect();
    let grid = 300;
    let (lo, hi) = if phase.greyed {
        (-max_steps, 0.0)
    } else {
        (0.0, max_steps)
    };
    let points = (0..=grid)
        .filter_map(|g| {
            let x = lo + (hi - lo) * g as f64 / grid as f64;
            let inside = if phase.greyed {
                x >= -common_steps
            } else {
                x <= common_steps
            };
            if !inside {
                return None;
            }
            let values: Vec<f64> = series
                .iter()
                .filter_map(|(steps, vals)| {
                    let i = steps.partition_point(|&s| s <= x);
                    (i > 0).then(|| vals[i - 1])
                })
                .collect();
            (values.len() == series.len()).then(|| {
                let (m, lo, hi) = band(&values, &mut rng);
                (x, m, lo, hi)
            })
        })
        .collect();
    let seeds = if series.len() > 1 {
        series
            .iter()
            .map(|(steps, vals)| {
                // The same step function as the band: each value holds until the next
                // episode ends.
                let mut line = Vec::with_capacity(2 * steps.len());
                for (i, (&x, &v)) in steps.iter().zip(vals).enumerate() {
                    if i > 0 {
                        line.push((x, vals[i - 1]));
                    }
                    line.push((x, v));
                }
                line
            })
            .collect()
    } else {
        Vec::new()
    };
    // Seeds take different numbers of steps per episode: each evaluation at its own steps.
    let evals = own_evals(runs, |k, e| e.env_steps as f64 + shift(runs[k]));
    Curve {
        label: String::new(),
        col: color(algo),
        greyed: phase.greyed,
        points,
        seeds,
        evals,
    }
}

fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    curves: &[Curve],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pts = curves.iter().flat_map(|c| c.points.iter());
    let marks = curves.iter().flat_map(|c| c.evals.iter());
    let lines = curves.iter().flat_map(|c| c.seeds.iter().flatten());
    let xs = pts
        .clone()
        .map(|p| p.0)
        .chain(lines.clone().map(|p| p.0))
        .chain(marks.clone().map(|m| m.0));
    let x_max = xs.clone().fold(1.0, f64::max);
    let x_min = xs.fold(0.0, f64::min);
    let y_min = pts
        .clone()
        .map(|p| p.2)
        .chain(marks.clone().map(|m| m.1))
        .chain(lines.clone().map(|p| p.1))
        .fold(-150.0, f64::min)
        .floor();
    let y_max = pts
        .map(|p| p.3)
        .chain(marks.map(|m| m.1))
        .chain(lines.map(|p| p.1))
        .fold(320.0, f64::max)
        .ceil();
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(42)
        .y_label_area_size(58)
        .build_cartesian_2d(x_min..x_max, y_min..y_max)
        .map_err(ReportError::draw("the learning curves"))?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .x_desc(x_label)
        .y_desc("score (rolling mean of 10 episodes)")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(ReportError::draw("the learning curves"))?;
    if x_min < 0.0 {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x_min, y_min), (0.0, y_max)],
                RGBColor(120, 120, 120).mix(0.08).filled(),
            )))
            .map_err(ReportError::draw("the learning curves"))?
            .label("pretraining (greyed; the measured phase starts at 0)")
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 5), (x + 18, y + 5)],
                    RGBColor(200, 200, 200).filled(),
                )
            });
    }
    chart
        .draw_series(DashedLineSeries::new(
            vec![(x_min, 300.0), (x_max, 300.0)],
            8,
            5,
            ShapeStyle::from(&BLACK).stroke_width(1),
        ))
        .map_err(ReportError::draw("the learning curves"))?
        .label("solved: 300")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
    for c in curves {
        let col = if c.greyed {
            let RGBColor(r, g, b) = c.col;
            // Halfway to grey: the same hue, clearly not the measured phase.
            let grey = |v: u8| ((v as u16 + 160) / 2) as u8;
            RGBColor(grey(r), grey(g), grey(b))
        } else {
            c.col
        };
        let name = if c.greyed {
            format!("{} (pretraining)", c.label)
        } else {
            c.label.clone()
        };
        for (k, line) in c.seeds.iter().enumerate() {
            let drawn = chart
                .draw_series(LineSeries::new(
                    line.iter().copied(),
                    ShapeStyle::from(&col.mix(0.45)).stroke_width(1),
                ))
                .map_err(ReportError::draw("the learning curves"))?;
            if k == 0 {
                drawn
                    .label(format!("{name}, each seed"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], col.mix(0.45))
                    });
            }
        }
        let upper: Vec<(f64, f64)> = c.points.iter().map(|p| (p.0, p.3)).collect();
        let lower: Vec<(f64, f64)> = c.points.iter().rev().map(|p| (p.0, p.2)).collect();
        let polygon: Vec<(f64, f64)> = upper.into_iter().chain(lower).collect();
        if polygon.len() > 2 {
            chart
                .draw_series(std::iter::once(Polygon::new(polygon, col.mix(0.18))))
                .map_err(ReportError::draw("the learning curves"))?;
        }
        chart
            .draw_series(LineSeries::new(
                c.points.iter().map(|p| (p.0, p.1)),
                ShapeStyle::from(&col).stroke_width(2),
            ))
            .map_err(ReportError::draw("the learning curves"))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 18, y)],
                    ShapeStyle::from(&col).stroke_width(3),
                )
            });
        if c.points.len() == 1 {
            // A phase of one episode (the stop rule can end one there) has no line to draw.
            chart
                .draw_series(
                    c.points
                        .iter()
                        .map(|p| Circle::new((p.0, p.1), 5, col.filled())),
                )
                .map_err(ReportError::draw("the learning curves"))?;
        }
        if !c.evals.is_empty() {
            // With several seeds the marks are many (each seed's own, in the env-steps
            // panel): smaller.
            let radius = if c.seeds.is_empty() { 4 } else { 3 };
            chart
                .draw_series(c.evals.iter().map(|&(x, y)| {
                    Circle::new((x, y), radius, ShapeStyle::from(&col).stroke_width(2))
                }))
                .map_err(ReportError::draw("the learning curves"))?
                .label(format!("{name} deterministic evaluation"))
                .legend(move |(x, y)| {
                    Circle::new((x + 9, y), 4, ShapeStyle::from(&col).stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(200, 200, 200))
        .draw()
        .map_err(ReportError::draw("the learning curves"))?;
    Ok(())
}

/// The SVG text of the two panels; `pretraining` holds the pretraining runs under the
/// study's protocol (empty otherwise).
pub fn svg(summary: &Summary, runs: &[RunData], pretraining: &[RunData]) -> Result<String> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(ReportError::draw("the learning curves"))?;
        let panels = root.split_evenly((1, 2));
        fn group<'a>(runs: &'a [RunData], name: &str) -> Vec<&'a RunData> {
            runs.iter().filter(|r| r.group == name).collect()
        }
        let (measured, greyed) = (Phase { greyed: false }, Phase { greyed: true });
        let sweep = summary.algos.iter().any(|a| !a.point.is_empty());
        let mut by_ep = Vec::new();
        let mut by_st = Vec::new();
        for (k, a) in summary.algos.iter().enumerate() {
            let col = if sweep {
                PALETTE[k % PALETTE.len()]
            } else {
                color(a.algo)
            };
            let styled = |mut c: Curve| {
                c.label = a.group.clone();
                c.col = col;
                c
            };
            let before = group(pretraining, &a.group);
            if !before.is_empty() {
                by_ep.push(styled(by_episode(a.algo, &before, greyed)));
                by_st.push(styled(by_steps(a.algo, &before, greyed)));
            }
            let now = group(runs, &a.group);
            by_ep.push(styled(by_episode(a.algo, &now, measured)));
            by_st.push(styled(by_steps(a.algo, &now, measured)));
        }
        let seeds = summary.seeds.len();
        // A title the panel's width holds; what the band and thin lines are goes on the axis.
        let (band, episode_axis, steps_axis) = if seeds > 1 {
            (
                format!(", mean of {seeds} seeds"),
                "episode (band: 95% bootstrap CI of the mean while every seed runs; thin lines: each seed)".to_string(),
                "environment steps (band and thin lines as left; circles: each seed's evaluations at its own steps)".to_string(),
            )
        } else {
            (String::new(), "episode".into(), "environment steps".into())
        };
        draw(
            &panels[0],
            &format!("Score vs episode{band}"),
            &episode_axis,
            &by_ep,
        )?;
        draw(
            &panels[1],
            &format!("Score vs env steps{band}"),
            &steps_axis,
            &by_st,
        )?;
        root.present()
            .map_err(ReportError::draw("the learning curves"))?;
    }
    Ok(text)
}

/// An SVG as PNG, text drawn with the system's fonts.
pub fn rasterise(svg: &str, path: &Path) -> Result<()> {
    let mut options = resvg::usvg::Options::default();
    let fonts = options.fontdb_mut();
    fonts.load_system_fonts();
    // fontdb's generic "sans-serif" is Arial; use a sans face this machine has.
    let sans = [
        "DejaVu Sans",
        "Liberation Sans",
        "Noto Sans",
        "FreeSans",
        "Arial",
    ]
    .into_iter()
    .find(|family| {
        fonts
            .faces()
            .any(|f| f.families.iter().any(|(name, _)| name == family))
    });
    if let Some(family) = sans {
        fonts.set_sans_serif_family(family);
    }
    let tree =
        resvg::usvg::Tree::from_str(svg, &options).map_err(ReportError::draw("the curves' SVG"))?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| ReportError::draw("curves.png")("an empty image"))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    let bytes = pixmap
        .encode_png()
        .map_err(ReportError::draw("curves.png"))?;
    crate::files::write_atomic(path, &bytes).map_err(ReportError::io("writing", path))
}

/// Writes curves.svg and curves.png; returns their paths.
pub fn write(
    dir: &Path,
    summary: &Summary,
    runs: &[RunData],
    pretraining: &[RunData],
) -> Result<Vec<PathBuf>> {
    let text = svg(summary, runs, pretraining)?;
    let [png_path, svg_path] = files(dir);
    crate::files::write_atomic(&svg_path, text.as_bytes())
        .map_err(ReportError::io("writing", &svg_path))?;
    rasterise(&text, &png_path)?;
    Ok(vec![png_path, svg_path])
}

/// Where [`write()`] puts the curves: the PNG, then the SVG it was rasterised from.
pub fn files(dir: &Path) -> [PathBuf; 2] {
    [dir.join("curves.png"), dir.join("curves.svg")]
}
