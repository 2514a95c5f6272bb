//! Log-log line charts as SVG (plotters' SVG backend writes `<text>` elements, so no font files
//! are needed).

use std::path::Path;

use plotters::prelude::*;

use crate::error::BenchError;

/// One curve: its legend name, points `(x, y)` (both > 0) and an optional text per point.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub labels: Vec<String>,
}

/// One panel of a chart.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn tick(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-2..1e5).contains(&a) {
        format!("{v:.0e}")
    } else if a >= 10.0 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// Padded log-range of the positive, finite values.
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return (0.1, 10.0);
    }
    if hi / lo < 10.0 {
        let m = (hi * lo).sqrt();
        return (m / 4.0, m * 4.0);
    }
    (lo / 1.6, hi * 1.6)
}

/// Draws `panels` in a `rows × cols` layout into the SVG file `path`.
pub fn draw(path: &Path, title: &str, rows: usize, cols: usize, panels: &[Panel]) -> Result<(), BenchError> {
    let size = (560 * cols as u32, 430 * rows as u32 + 40);
    let e = |source| BenchError::Plot { path: path.to_path_buf(), source };
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(e)?;
    for (area, p) in root.split_evenly((rows, cols)).iter().zip(panels) {
        let pts = || p.series.iter().flat_map(|s| s.points.iter());
        let (x0, x1) = log_range(pts().map(|q| q.0));
        let (y0, y1) = log_range(pts().map(|q| q.1));
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(p.x_label.as_str())
            .y_desc(p.y_label.as_str())
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(e)?;
        for (i, s) in p.series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|q| q.0 > 0.0 && q.1 > 0.0).collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(e)?
                .label(s.name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            chart.draw_series(pts.iter().map(|&q| Circle::new(q, 3, color.filled()))).map_err(e)?;
            let labelled = s.points.iter().zip(&s.labels).filter(|(q, _)| q.0 > 0.0 && q.1 > 0.0);
            chart
                .draw_series(labelled.map(|(&q, l)| Text::new(l.clone(), q, ("sans-serif", 11).into_font().color(&color))))
                .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 11))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}
