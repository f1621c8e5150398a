//! Bars: one value per category and series, side by side, categories down the page. The Euler
//! error of each joint for each method (`daelstm score --metrics joints`) is this picture.

use std::path::Path;

use daelstm_core::{Error, Result};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;

use super::{DrawResult, PALETTE, Picture, legend, save, text};

/// Draws, for every category (a row, first at the top), one horizontal bar per series of
/// `(name, values)` (a value per category each), titled `title`, the values' axis described by
/// `x_label`, and writes a PNG or SVG by `out`'s extension. Values that are not finite are left
/// out; an error names `out` when the series and categories disagree or nothing is finite.
pub fn bars(
    title: &str,
    x_label: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
    out: &Path,
) -> Result<()> {
    let invalid =
        |why: String| Error::invalid(out.display().to_string(), format!("{title}: {why}"));
    if let Some((name, values)) = series.iter().find(|(_, v)| v.len() != categories.len()) {
        return Err(invalid(format!(
            "`{name}` has {} values for {} categories",
            values.len(),
            categories.len()
        )));
    }
    let high = series
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !high.is_finite() {
        return Err(invalid("nothing to draw (no finite value)".into()));
    }
    // A band of bars per category.
    let band = 8 + 7 * series.len() as u32;
    let size = (800, 110 + band * categories.len() as u32);
    let picture = Bars {
        title: title.into(),
        x_label: x_label.into(),
        categories: categories.to_vec(),
        series: series.to_vec(),
        // Room on the right for the legend.
        x_max: if high > 0.0 { 1.3 * high } else { 1.0 },
    };
    save(out, size, &picture)
}

struct Bars {
    title: String,
    x_label: String,
    categories: Vec<String>,
    series: Vec<(String, Vec<f64>)>,
    x_max: f64,
}

impl Picture for Bars {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let n = self.categories.len();
        // Category i fills [n - 1 - i, n - i) of the vertical axis, so the first is at the top;
        // its label sits at the band's middle.
        let name_at = |y: &f64| {
            let row = n as f64 - 1.0 - y.floor();
            self.categories
                .get(row as usize)
                .cloned()
                .unwrap_or_default()
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, text(18.0, BLACK))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(110)
            .build_cartesian_2d(0.0..self.x_max, Rows(n))?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_label_formatter(&name_at)
            .label_style(text(12.0, BLACK))
            .axis_desc_style(text(14.0, BLACK))
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()?;
        let width = 0.8 / self.series.len().max(1) as f64;
        for (s, (name, values)) in self.series.iter().enumerate() {
            let color = PALETTE[s % PALETTE.len()];
            let rectangles = values
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .map(move |(i, &v)| {
                    // Series top to bottom within the band, in legend order.
                    let top = (n - i) as f64 - 0.1 - s as f64 * width;
                    Rectangle::new([(0.0, top - width), (v, top)], color.filled())
                });
            chart
                .draw_series(rectangles)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 18, y + 5)], color.filled())
                });
        }
        legend(&mut chart)
    }
}

/// The vertical axis: `0..rows`, a key point (so a label) at the middle of each unit band.
struct Rows(usize);

impl Ranged for Rows {
    type ValueType = f64;
    type FormatOption = DefaultFormatting;

    fn map(&self, v: &f64, (from, to): (i32, i32)) -> i32 {
        from + ((to - from) as f64 * v / self.0.max(1) as f64).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, _: Hint) -> Vec<f64> {
        (0..self.0).map(|i| i as f64 + 0.5).collect()
    }

    fn range(&self) -> std::ops::Range<f64> {
        0.0..self.0 as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_a_bar_per_category_and_series_and_refuses_a_mismatch() {
        let dir = std::env::temp_dir().join(format!("daelstm-bars-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let joints: Vec<String> = ["Neck", "LeftArm", "RightHand"].map(String::from).to_vec();
        let series = vec![
            ("zero-velocity".to_string(), vec![0.04, 0.07, 0.09]),
            ("model".to_string(), vec![0.05, f64::NAN, 0.08]),
        ];
        let png = dir.join("bars.png");
        bars("smoking at 80 ms", "rad", &joints, &series, &png).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 3000);
        let svg = dir.join("bars.svg");
        bars("smoking at 80 ms", "rad", &joints, &series, &svg).unwrap();
        let svg = std::fs::read_to_string(&svg).unwrap();
        // A bar per finite value in its series' colour, plus the legend's swatch.
        let in_colour = |c: RGBColor| {
            let fill = format!("fill=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
            svg.lines()
                .filter(|l| l.contains("<rect") && l.contains(&fill))
                .count()
        };
        assert_eq!(in_colour(PALETTE[0]), 3 + 1, "{svg}");
        assert_eq!(in_colour(PALETTE[1]), 2 + 1, "{svg}");
        // Every joint is labelled.
        for j in &joints {
            assert!(svg.contains(j.as_str()), "no label {j}");
        }
        let short = vec![("model".to_string(), vec![0.1])];
        let err = bars("t", "rad", &joints, &short, &dir.join("x.png")).unwrap_err();
        assert!(err.to_string().contains("1 values for 3"), "{err}");
        let nothing = vec![("model".to_string(), vec![f64::NAN; 3])];
        assert!(bars("t", "rad", &joints, &nothing, &dir.join("y.png")).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
