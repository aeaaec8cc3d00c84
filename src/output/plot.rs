//! PNG plots of measure results (time series, and surface points with their fitted line).
//!
//! Text is drawn with DejaVu Sans compiled into the binary (the `dejavu` crate, rendered by
//! plotters' pure-Rust `ab_glyph` backend), so plots need no system fonts or fontconfig.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

const SIZE: (u32, u32) = (800, 500);
const FONT: &str = "sans-serif";

#[derive(thiserror::Error, Debug)]
pub enum PlotError {
    #[error("nothing to plot in `{}`: {what} is empty", path.display())]
    Empty { path: PathBuf, what: &'static str },
    #[error("cannot plot `{}`: {what} has a non-finite value", path.display())]
    NotFinite { path: PathBuf, what: &'static str },
    #[error("cannot draw plot `{}`: {reason}", path.display())]
    Draw { path: PathBuf, reason: String },
}

/// A line plot of `(x, y)` points in the order given.
pub fn series_png(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    points: &[(f64, f64)],
) -> Result<(), PlotError> {
    check(path, points, "the series")?;
    draw(path, title, x_label, y_label, bounds(points), |chart| {
        chart.draw_series(LineSeries::new(
            points.iter().copied(),
            BLUE.stroke_width(2),
        ))?;
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, BLUE.filled())))?;
        Ok(())
    })
}

/// Two line series on one chart (e.g. two codes' curves): `a` in blue, `b` in red, named
/// in the title, which says which is which.
pub fn two_series_png(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    a: (&str, &[(f64, f64)]),
    b: (&str, &[(f64, f64)]),
) -> Result<(), PlotError> {
    check(path, a.1, "the first series")?;
    check(path, b.1, "the second series")?;
    let all: Vec<(f64, f64)> = a.1.iter().chain(b.1).copied().collect();
    let title = format!("{title} (blue: {}, red: {})", a.0, b.0);
    draw(path, &title, x_label, y_label, bounds(&all), |chart| {
        chart.draw_series(LineSeries::new(a.1.iter().copied(), BLUE.stroke_width(2)))?;
        chart.draw_series(LineSeries::new(b.1.iter().copied(), RED.stroke_width(1)))?;
        Ok(())
    })
}

/// Points as dots with a line through `line` (e.g. a fit's two end points) on top.
pub fn scatter_with_line_png(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    points: &[(f64, f64)],
    line: &[(f64, f64)],
) -> Result<(), PlotError> {
    check(path, points, "the points")?;
    check(path, line, "the line")?;
    let all: Vec<(f64, f64)> = points.iter().chain(line).copied().collect();
    draw(path, title, x_label, y_label, bounds(&all), |chart| {
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?;
        chart.draw_series(LineSeries::new(line.iter().copied(), RED.stroke_width(2)))?;
        Ok(())
    })
}

fn check(path: &Path, points: &[(f64, f64)], what: &'static str) -> Result<(), PlotError> {
    if points.is_empty() {
        return Err(PlotError::Empty {
            path: path.into(),
            what,
        });
    }
    if points.iter().any(|(x, y)| !x.is_finite() || !y.is_finite()) {
        return Err(PlotError::NotFinite {
            path: path.into(),
            what,
        });
    }
    Ok(())
}

/// Axis ranges covering the points with a 5 % margin (and a unit span for a single value).
fn bounds(points: &[(f64, f64)]) -> ((f64, f64), (f64, f64)) {
    let span = |vals: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 };
        (lo - pad, hi + pad)
    };
    (
        span(&mut points.iter().map(|p| p.0)),
        span(&mut points.iter().map(|p| p.1)),
    )
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;
type DrawResult =
    Result<(), DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

/// Shared frame: white canvas, title, labelled mesh; `body` draws the data.
fn draw(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64)),
    body: impl FnOnce(&mut Chart) -> DrawResult,
) -> Result<(), PlotError> {
    let fail = |reason: String| PlotError::Draw {
        path: path.into(),
        reason,
    };
    register_font().map_err(fail)?;
    let render = || -> DrawResult {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 18))
            .draw()?;
        body(&mut chart)?;
        root.present()
    };
    render().map_err(|e| fail(e.to_string()))
}

/// Registers the bundled font once per process (plotters keeps a global font table).
fn register_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "the bundled DejaVu Sans font could not be loaded".to_string())
        })
        .clone()
}

#[cfg(test)]
mod tests {
    use super::*;

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    fn assert_png(path: &Path) {
        let bytes = std::fs::read(path).unwrap();
        println!("{}: {} bytes", path.display(), bytes.len());
        assert!(bytes.len() > 1000, "suspiciously small PNG");
        assert_eq!(bytes[..8], PNG_SIGNATURE);
        // IHDR holds the size: width and height as big-endian u32 at bytes 16..24.
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!((w, h), SIZE);
    }

    #[test]
    fn series_writes_a_png() {
        let path = std::env::temp_dir().join("demdeck_measure_series.png");
        let pts: Vec<(f64, f64)> = (0..50)
            .map(|i| {
                let t = i as f64 * 0.05;
                (t, 1.0 - 0.6 * (1.0 - (-t / 0.5).exp()))
            })
            .collect();
        series_png(
            &path,
            "Mass retained on the screen",
            "time [s]",
            "retained [-]",
            &pts,
        )
        .unwrap();
        assert_png(&path);
    }

    #[test]
    fn scatter_with_line_writes_a_png() {
        let path = std::env::temp_dir().join("demdeck_measure_scatter.png");
        let pts: Vec<(f64, f64)> = (0..8)
            .map(|i| {
                (
                    i as f64 * 5.0,
                    30.0 - 0.577 * i as f64 * 5.0 + (i % 3) as f64,
                )
            })
            .collect();
        let line = [(0.0, 31.0), (35.0, 31.0 - 0.577 * 35.0)];
        scatter_with_line_png(&path, "fit", "r [mm]", "top [mm]", &pts, &line).unwrap();
        assert_png(&path);
    }

    #[test]
    fn empty_and_non_finite_are_refused() {
        let path = Path::new("/nonexistent/never.png");
        let err = series_png(path, "t", "x", "y", &[]).unwrap_err();
        assert!(matches!(err, PlotError::Empty { .. }), "{err}");
        let err = series_png(path, "t", "x", "y", &[(0.0, f64::NAN)]).unwrap_err();
        assert!(matches!(err, PlotError::NotFinite { .. }), "{err}");
    }
}
