//! Pictures of motion and of how well it is predicted, drawn without Python: the paper's pose
//! strips (Fig. 3 and 7, [`strip`]), curves against a horizon or an epoch (error, loss, class
//! probability, D-AE error against dropout rate: Fig. 2, 5, 6, [`curves`]), dependency graphs of
//! the five main joints (Fig. 4, [`graph`]), bars of the error joint by joint ([`bars`]), an
//! animated GIF of truth beside predictions ([`animation`]) and a self-contained HTML viewer that
//! plays sequences in 3D ([`viewer`]).
//!
//! Still pictures are PNG or SVG, chosen by the output's extension ([`Format`]). Everything is
//! drawn by plotters into memory and written with [`write_atomically`], so a failed or interrupted
//! drawing never leaves half a file. Text uses DejaVu Sans, which ships in the crate (`plot/font/`,
//! with its licence): the same picture on every machine, and no system font library.

pub mod animation;
pub mod bars;
pub mod curves;
pub mod figure;
pub mod graph;
pub mod strip;
pub mod viewer;

use std::path::Path;
use std::sync::Once;

use daelstm_core::io::write_atomically;
use daelstm_core::{Error, Motion, Result};
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

pub use bars::bars;
pub use curves::{Chart, Series, curves};
pub use graph::{GraphPanel, dependency_graphs};

/// One motion to draw, with the name it is shown under (e.g. "ground truth", a run's name).
#[derive(Clone, Copy, Debug)]
pub struct Sequence<'a> {
    /// The label of its row or panel.
    pub name: &'a str,
    /// Its frames; FK gives the joint positions that are drawn.
    pub motion: &'a Motion,
}

/// The file format of a still picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// A PNG bitmap (RGB, 8 bits).
    Png,
    /// An SVG drawing: lines and text stay sharp when scaled.
    Svg,
}

impl Format {
    /// The format `path`'s extension names (`.png` or `.svg`, any case); an error names the file.
    pub fn of(path: &Path) -> Result<Format> {
        match path
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => Err(Error::invalid(
                path.display().to_string(),
                "a picture is written as .png or .svg",
            )),
        }
    }
}

/// The font family every picture's text is drawn in.
pub(crate) const FONT: &str = "sans-serif";

/// Registers the bundled font once per process; plotters' ab_glyph text looks fonts up by name.
fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("font/DejaVuSans.ttf");
        for style in [FontStyle::Normal, FontStyle::Bold] {
            // The bytes are a valid TrueType font known at compile time; failure is a build bug.
            register_font(FONT, style, bytes).unwrap_or_else(|_| panic!("bundled font is valid"));
        }
    });
}

/// Colours of the data series, one per series in turn (matplotlib's `tab10`, which readers of the
/// paper's figures know), then again from the start.
pub(crate) const PALETTE: [RGBColor; 10] = [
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

/// Something plotters can draw on any backend: the bitmap one for PNG and GIF frames, the SVG one.
pub(crate) trait Picture {
    /// Draws the whole picture on `area` (the full canvas, white already).
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// What drawing on a backend returns.
pub(crate) type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// The legend of every chart: the series' names in the upper right, on a white box.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .label_font(text(13.0, BLACK))
        .draw()
}

/// An error about the picture being written to `out`.
pub(crate) fn failed(out: &Path, what: impl std::fmt::Display) -> Error {
    Error::invalid(out.display().to_string(), format!("drawing: {what}"))
}

/// Draws `picture` on a white `size` canvas and writes it to `out` as its extension says.
pub(crate) fn save(out: &Path, size: (u32, u32), picture: &impl Picture) -> Result<()> {
    let bytes = match Format::of(out)? {
        Format::Png => encode_png(out, size, &rgb(out, size, picture)?)?,
        Format::Svg => {
            register_fonts();
            let mut svg = String::new();
            {
                let area = SVGBackend::with_string(&mut svg, size).into_drawing_area();
                area.fill(&WHITE).map_err(|e| failed(out, e))?;
                picture.draw(&area).map_err(|e| failed(out, e))?;
                area.present().map_err(|e| failed(out, e))?;
            }
            svg.into_bytes()
        }
    };
    create_parent(out)?;
    write_atomically(out, &bytes)
}

/// `picture` drawn on a white `size` canvas: `width * height * 3` bytes of RGB, row by row.
pub(crate) fn rgb(out: &Path, size: (u32, u32), picture: &impl Picture) -> Result<Vec<u8>> {
    register_fonts();
    let mut buffer = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let area = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        area.fill(&WHITE).map_err(|e| failed(out, e))?;
        picture.draw(&area).map_err(|e| failed(out, e))?;
        area.present().map_err(|e| failed(out, e))?;
    }
    Ok(buffer)
}

/// PNG bytes of an RGB buffer.
fn encode_png(out: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| failed(out, e))?;
    writer.write_image_data(rgb).map_err(|e| failed(out, e))?;
    writer.finish().map_err(|e| failed(out, e))?;
    Ok(bytes)
}

/// Creates the folder `out` goes into, so that `--out plots/x.png` works on a fresh checkout.
pub(crate) fn create_parent(out: &Path) -> Result<()> {
    match out.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e)),
        None => Ok(()),
    }
}

/// A text style of the bundled font at `size` pixels in `color`.
pub(crate) fn text(size: f64, color: RGBColor) -> TextStyle<'static> {
    (FONT, size).into_font().color(&color)
}
