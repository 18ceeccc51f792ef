//! Learning curves: one evaluation metric against frames for several runs, runs of one
//! configuration (differing only in seed) drawn as their mean with a 95% confidence band, one
//! colour per configuration (and any other mean-and-band curves, such as reward curves). Drawn with plotters into an RGB buffer and written as a PNG.
//! The curves of run folders are read by [`crate::rl::learning_curves`]; a figure's errors are
//! the envs crate's ([`EnvError`]), whose output module writes every image.

use std::path::Path;

use super::font::register_font;
use lfvoid_envs::output::RgbImage;
use lfvoid_envs::EnvError;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

/// Which evaluation metric to draw (`--metric`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
#[clap(rename_all = "snake_case")]
pub enum Metric {
    /// Fraction of evaluation episodes solved.
    SuccessRate,
    /// Markers wiped at the episodes' ends (Wipe).
    MeanMarkersWiped,
    /// Mean true return.
    MeanReturn,
}

impl Metric {
    /// The axes of its plot: frames against the metric, success rates on [0, 1].
    pub fn axes(self) -> Axes<'static> {
        let y_range = (self == Metric::SuccessRate).then_some((0.0, 1.0));
        Axes { x: "frames", y: self.key(), y_range }
    }

    /// The key in eval.jsonl.
    pub fn key(self) -> &'static str {
        match self {
            Metric::SuccessRate => "success_rate",
            Metric::MeanMarkersWiped => "mean_markers_wiped",
            Metric::MeanReturn => "mean_return",
        }
    }
}

/// One curve: x, mean and the 95% interval's half-width, and how many series it averages.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// The label (for runs: the configuration's settings but the seed).
    pub label: String,
    /// (x, mean, half-width of the 95% interval).
    pub points: Vec<(u64, f64, f64)>,
    /// Series averaged, and what one and several of them are called ("run", "runs").
    pub members: (usize, &'static str, &'static str),
}

impl Curve {
    /// The legend entry: the label and the count, "1 run" or "3 runs".
    pub fn legend(&self) -> String {
        let (n, one, many) = self.members;
        format!("{} ({n} {})", self.label, if n == 1 { one } else { many })
    }
}

/// What a figure's axes say and span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes<'a> {
    /// The x axis's description.
    pub x: &'a str,
    /// The y axis's description.
    pub y: &'a str,
    /// A fixed y range (success rates on [0, 1]); None fits the data.
    pub y_range: Option<(f64, f64)>,
}

/// The mean of `values` and the half-width of its 95% interval (Student's t; 0 for one value).
pub fn mean_band(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, t95(values.len().saturating_sub(1)) * (var / n).sqrt())
}

/// The y range of data spanning [lo, hi]: widened to 1 around a flat series (whose ticks would
/// all round to one label), else padded by 5%.
fn fitted_range(lo: f64, hi: f64) -> (f64, f64) {
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span < 1e-9 * hi.abs().max(1.0) {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

/// A tick label with as many decimals as ticks a tenth of `span` apart need.
fn tick_label(value: f64, span: f64) -> String {
    let decimals = (-(span / 10.0).log10().floor()).clamp(0.0, 9.0) as usize;
    format!("{value:.decimals$}")
}

/// Student's t quantile for a two-sided 95% interval with `dof` degrees of freedom.
fn t95(dof: usize) -> f64 {
    const TABLE: [f64; 10] = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228];
    match dof {
        0 => 0.0,
        1..=10 => TABLE[dof - 1],
        11..=30 => 2.1,
        _ => 1.96,
    }
}

/// Draws `curves` on `axes` into the PNG `out` (width x height pixels).
pub fn draw(curves: &[Curve], axes: &Axes<'_>, out: &Path, size: (u32, u32)) -> Result<(), EnvError> {
    register_font()?;
    let draw_error = |e: DrawingAreaErrorKind<_>| EnvError::Draw { path: out.to_owned(), source: e.into() };
    let mut rgb = vec![255u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let points = curves.iter().flat_map(|c| c.points.iter());
        let max_frames = points.clone().map(|p| p.0).max().unwrap_or(1).max(1);
        let (lo, hi) = axes.y_range.unwrap_or_else(|| {
            let lo = points.clone().map(|p| p.1 - p.2).fold(f64::INFINITY, f64::min);
            fitted_range(lo, points.map(|p| p.1 + p.2).fold(f64::NEG_INFINITY, f64::max))
        });
        let mut chart = ChartBuilder::on(&root)
            .margin(20)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0u64..max_frames, lo..hi)
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .x_desc(axes.x)
            .y_desc(axes.y)
            .y_label_formatter(&|v| tick_label(*v, hi - lo))
            .draw()
            .map_err(draw_error)?;
        for (i, curve) in curves.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            let band: Vec<(u64, f64)> = curve
                .points
                .iter()
                .map(|p| (p.0, p.1 + p.2))
                .chain(curve.points.iter().rev().map(|p| (p.0, p.1 - p.2)))
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.2)))).map_err(draw_error)?;
            chart
                .draw_series(LineSeries::new(curve.points.iter().map(|p| (p.0, p.1)), colour.stroke_width(2)))
                .map_err(draw_error)?
                .label(curve.legend())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(draw_error)?;
        root.present().map_err(draw_error)?;
    }
    let image = RgbImage { width: size.0 as usize, height: size.1 as usize, pixels: rgb };
    image.write_png(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_series_get_a_range_whose_ticks_differ() {
        let (lo, hi) = fitted_range(0.0, 0.0);
        assert_eq!((lo, hi), (-0.5, 0.5));
        let labels: Vec<String> = [-0.5, -0.4, 0.0, 0.1].iter().map(|&v| tick_label(v, hi - lo)).collect();
        assert_eq!(labels, ["-0.5", "-0.4", "0.0", "0.1"]);
        assert_eq!(tick_label(0.0126, 0.02), "0.013");
        assert_eq!(tick_label(1500.0, 2000.0), "1500");
    }

    #[test]
    fn legends_count_one_run_in_the_singular() {
        let curve = |n| Curve { label: "led true".into(), points: vec![], members: (n, "run", "runs") };
        assert_eq!(curve(1).legend(), "led true (1 run)");
        assert_eq!(curve(3).legend(), "led true (3 runs)");
        assert_eq!(Metric::SuccessRate.axes().y_range, Some((0.0, 1.0)));
    }
}
