//! Curves: named series of points against one axis. The paper's error-against-horizon plots
//! (Euler angle, MPJPE), class probability over time (Fig. 5, 6), D-AE error against the
//! joint-dropout rate (Fig. 2) and a run's loss per epoch are all this one picture.

use std::path::Path;

use daelstm_core::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, PALETTE, Picture, legend, save, text};

/// One named line: `(x, y)` points in the order they are joined. Points that are not finite
/// (a `NaN` error, say) are left out.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend entry.
    pub name: String,
    /// The points, joined in this order.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series named `name` through `points`.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
        }
    }
}

/// Titles and size of a curve chart. [`curves`] is the short way to draw one.
#[derive(Clone, Debug, PartialEq)]
pub struct Chart {
    /// The caption above the chart.
    pub title: String,
    /// The horizontal axis' description, e.g. `horizon (ms)`.
    pub x_label: String,
    /// The vertical axis' description, e.g. `Euler angle error`.
    pub y_label: String,
    /// The picture's size in pixels (SVG: in user units).
    pub size: (u32, u32),
    /// Whether the vertical axis starts at 0 (errors and losses) rather than at the lowest point.
    pub from_zero: bool,
    /// Whether a unit is as long on both axes, as on a map (a path seen from above): the
    /// narrower range widens about its middle.
    pub equal_axes: bool,
}

impl Chart {
    /// An 800 x 500 chart with these titles, its vertical axis from 0.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Chart {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            size: (800, 500),
            from_zero: true,
            equal_axes: false,
        }
    }

    /// Draws `series` (one colour each, with a legend) and writes the chart to `out`: PNG or SVG
    /// by its extension. An error names `out` if no series has a finite point.
    pub fn draw(&self, series: &[Series], out: &Path) -> Result<()> {
        let finite: Vec<Series> = series
            .iter()
            .map(|s| Series {
                name: s.name.clone(),
                points: s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect(),
            })
            .collect();
        let all = || finite.iter().flat_map(|s| s.points.iter().copied());
        if all().next().is_none() {
            return Err(Error::invalid(
                out.display().to_string(),
                format!(
                    "{}: nothing to draw (no series has a finite point)",
                    self.title
                ),
            ));
        }
        let (x, y) = self.ranges(&finite);
        let picture = Curves {
            chart: self.clone(),
            series: finite,
            x,
            y,
        };
        save(out, self.size, &picture)
    }

    /// The plotting area's width and height in pixels: the picture less its margin, caption
    /// and axis labels.
    fn plot_area(&self) -> (f64, f64) {
        let width = f64::from(self.size.0) - 2.0 * MARGIN - Y_LABELS;
        let height = f64::from(self.size.1) - 2.0 * MARGIN - X_LABELS - CAPTION;
        (width.max(1.0), height.max(1.0))
    }

    /// The horizontal and the vertical axis' ranges for `series`, whose points are finite.
    fn ranges(&self, series: &[Series]) -> ((f64, f64), (f64, f64)) {
        // Room above the highest point for the legend (a line per series, upper right), so that
        // it does not hide the curves' ends.
        let legend = 0.08 + 0.07 * series.len() as f64;
        let span = |values: Vec<f64>, from_zero: bool, top: f64| {
            let mut low = values.iter().copied().fold(f64::INFINITY, f64::min);
            let mut high = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if from_zero {
                low = low.min(0.0);
            }
            if high - low < 1e-12 {
                // One value only: give it room instead of an empty range.
                (low, high) = (
                    low - 0.5 * low.abs().max(1.0),
                    high + 0.5 * high.abs().max(1.0),
                );
            }
            let pad = 0.05 * (high - low);
            (
                if from_zero && low >= 0.0 {
                    low
                } else {
                    low - pad
                },
                high + pad.max(top * (high - low)),
            )
        };
        let all = || series.iter().flat_map(|s| s.points.iter().copied());
        let mut x = span(all().map(|p| p.0).collect(), false, 0.0);
        let mut y = span(all().map(|p| p.1).collect(), self.from_zero, legend);
        if self.equal_axes {
            let (w, h) = self.plot_area();
            let aspect = w / h;
            let widen = |(low, high): (f64, f64), width: f64| {
                let middle = 0.5 * (low + high);
                (middle - 0.5 * width, middle + 0.5 * width)
            };
            let (wx, wy) = (x.1 - x.0, y.1 - y.0);
            if wx < wy * aspect {
                x = widen(x, wy * aspect);
            } else {
                y = widen(y, wx / aspect);
            }
        }
        (x, y)
    }
}

/// Draws `series` against a common horizontal axis, titled `title`, axes described by `x_label`
/// and `y_label`, and writes an 800 x 500 PNG or SVG (by `out`'s extension) with a legend. The
/// vertical axis starts at 0; use [`Chart`] for another size or range.
///
/// ```no_run
/// use daelstm_metrics::plot::{Series, curves};
/// let ours = Series::new("DAE-LSTM", vec![(80.0, 0.3), (160.0, 0.5), (320.0, 0.8)]);
/// let zero = Series::new("zero-velocity", vec![(80.0, 0.39), (160.0, 0.68), (320.0, 0.99)]);
/// curves("walking", "horizon (ms)", "Euler angle error", &[ours, zero],
///        std::path::Path::new("walking.svg"))?;
/// # Ok::<(), daelstm_core::Error>(())
/// ```
pub fn curves(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    out: &Path,
) -> Result<()> {
    Chart::new(title, x_label, y_label).draw(series, out)
}

/// Pixels around the plotting area: the margin, the axis labels' areas and the caption's
/// height (its 20-pixel font and the gap below it).
const MARGIN: f64 = 14.0;
const X_LABELS: f64 = 44.0;
const Y_LABELS: f64 = 64.0;
const CAPTION: f64 = 30.0;

struct Curves {
    chart: Chart,
    series: Vec<Series>,
    x: (f64, f64),
    y: (f64, f64),
}

impl Picture for Curves {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let mut chart = ChartBuilder::on(area)
            .caption(&self.chart.title, text(20.0, BLACK))
            .margin(MARGIN as u32)
            .x_label_area_size(X_LABELS as u32)
            .y_label_area_size(Y_LABELS as u32)
            .build_cartesian_2d(self.x.0..self.x.1, self.y.0..self.y.1)?;
        chart
            .configure_mesh()
            .x_desc(&self.chart.x_label)
            .y_desc(&self.chart.y_label)
            .label_style(text(13.0, BLACK))
            .axis_desc_style(text(14.0, BLACK))
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()?;
        for (i, s) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(2),
                ))?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(2))
                });
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        legend(&mut chart)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path 60 m long and 4 m wide keeps its shape: a metre spans as many pixels either way.
    #[test]
    fn equal_axes_keep_a_unit_as_long_either_way() {
        let path = Series::new("walked", vec![(0.0, 0.0), (-4.0, -30.0), (-2.0, -60.0)]);
        let mut chart = Chart::new("path", "x (m)", "z (m)");
        chart.size = (800, 600);
        let ((x0, x1), (y0, y1)) = chart.ranges(std::slice::from_ref(&path));
        assert!(x1 - x0 < 0.2 * (y1 - y0), "unequal by default");
        chart.equal_axes = true;
        let ((x0, x1), (y0, y1)) = chart.ranges(&[path]);
        let (w, h) = chart.plot_area();
        let per_pixel = ((x1 - x0) / w, (y1 - y0) / h);
        assert!((per_pixel.0 - per_pixel.1).abs() < 1e-12, "{per_pixel:?}");
        assert!(x0 < -4.0 && x1 > 0.0 && y0 < -60.0 && y1 > 0.0);
    }
}
