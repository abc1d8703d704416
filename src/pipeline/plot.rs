//! The run report's charts, drawn with plotters (axes, ticks, units, legends) into an RGB
//! buffer: the SfM points' distances to the scan, the coarse search's candidates and the
//! refinement's RMSE and scale per iteration. Text uses DejaVu Sans, embedded, so no system
//! font library is needed.

use image::RgbImage;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use super::registration_check::{CandidateRow, DistanceHistogram};

/// The font family the charts name.
const FONT: &str = "sans-serif";

/// A chart failed to draw (plotters' message).
pub type PlotError = String;

fn register_embedded_font() -> Result<(), PlotError> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok());
    if ok { Ok(()) } else { Err("the embedded DejaVu Sans font could not be read".into()) }
}

/// Draws with `draw` on a white `width` × `height` canvas.
fn render(
    width: u32,
    height: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<RgbImage, PlotError> {
    register_embedded_font()?;
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    RgbImage::from_raw(width, height, buf).ok_or_else(|| "chart buffer of the wrong size".into())
}

fn err(e: impl std::fmt::Display) -> PlotError {
    e.to_string()
}

/// A tick label for an axis whose labels are about `step` apart: as many decimals as tell
/// neighbours apart, exponent form for very large or very small steps.
pub fn tick(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !(step.is_finite() && step > 0.0) {
        return format!("{v:.3e}");
    }
    if !(1e-4..1e5).contains(&step) {
        return format!("{v:.2e}");
    }
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// A number for a legend or a title: 3 significant digits.
pub fn figure(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    }
}

/// Ticks for a span of `span` with about 8 labels.
fn label_step(span: f64) -> f64 {
    span / 8.0
}

/// The histogram of the SfM points' distances to the scan, with the gate's threshold as a
/// red line and the points beyond the last bin as a grey bar at the right.
pub fn distance_histogram(h: &DistanceHistogram, width: u32, height: u32) -> Result<RgbImage, PlotError> {
    render(width, height, |root| {
        let bins = h.counts.len();
        let end = h.bin_width * bins as f64;
        // Room for the overflow bar: three bins' width after a gap of one.
        let x_max = end + 4.0 * h.bin_width;
        // Head room for the legend.
        let top = h.counts.iter().copied().max().unwrap_or(0).max(h.overflow).max(1) as f64 * 1.4;
        let mut chart = ChartBuilder::on(root)
            .caption("SfM points' distance to the scan after registration", (FONT, 18))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(64)
            .build_cartesian_2d(0f64..x_max.max(f64::MIN_POSITIVE), 0f64..top)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("distance to the nearest scan vertex (scan units)")
            .y_desc("SfM points")
            .x_label_formatter(&|v| if *v <= end * 1.0001 { tick(*v, label_step(x_max)) } else { String::new() })
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .draw()
            .map_err(err)?;
        let blue = RGBColor(60, 110, 180);
        chart
            .draw_series(h.counts.iter().enumerate().map(|(k, &c)| {
                let x0 = k as f64 * h.bin_width;
                Rectangle::new([(x0, 0.0), (x0 + h.bin_width, c as f64)], blue.filled())
            }))
            .map_err(err)?
            .label(format!("points per bin ({} bins)", bins))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], blue.filled()));
        let grey = RGBColor(150, 150, 150);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(end + h.bin_width, 0.0), (x_max, h.overflow as f64)],
                grey.filled(),
            )))
            .map_err(err)?
            .label(format!("beyond {}: {} points", figure(end), h.overflow))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], grey.filled()));
        chart
            .draw_series(LineSeries::new([(h.threshold, 0.0), (h.threshold, top)], RED.stroke_width(2)))
            .map_err(err)?
            .label(format!("1 % of the scan's size = {} (the gate)", figure(h.threshold)))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], RED.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)
    })
}

/// The coarse search's candidates: per candidate (the chosen one first), its coarse score and,
/// for the finalists, its final score.
pub fn candidate_scores(rows: &[CandidateRow], width: u32, height: u32) -> Result<RgbImage, PlotError> {
    render(width, height, |root| {
        let n = rows.len().max(1);
        let top = rows
            .iter()
            .flat_map(|r| [Some(r.coarse_score), r.final_score])
            .flatten()
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max)
            .max(f64::MIN_POSITIVE)
            * 1.45;
        let mut chart = ChartBuilder::on(root)
            .caption("Coarse alignment: the start poses it kept", (FONT, 18))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(72)
            .build_cartesian_2d(-0.5f64..n as f64 - 0.5, 0f64..top)
            .map_err(err)?;
        let chosen_label = |v: &f64| {
            let k = v.round();
            if (v - k).abs() > 1e-6 || k < 0.0 || k as usize >= rows.len() {
                return String::new();
            }
            let k = k as usize;
            if rows[k].chosen { format!("#{} (chosen)", k + 1) } else { format!("#{}", k + 1) }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n + 1)
            .x_label_formatter(&chosen_label)
            .y_label_formatter(&|v| tick(*v, label_step(top)))
            .x_desc("candidate")
            .y_desc("score (scan units; lower is better)")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .draw()
            .map_err(err)?;
        let blue = RGBColor(60, 110, 180);
        let orange = RGBColor(230, 140, 30);
        chart
            .draw_series(rows.iter().enumerate().map(|(k, r)| {
                let x = k as f64;
                Rectangle::new([(x - 0.35, 0.0), (x - 0.02, r.coarse_score)], blue.filled())
            }))
            .map_err(err)?
            .label("coarse score (subsamples)")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], blue.filled()));
        chart
            .draw_series(rows.iter().enumerate().filter_map(|(k, r)| {
                let x = k as f64;
                r.final_score.map(|s| Rectangle::new([(x + 0.02, 0.0), (x + 0.35, s)], orange.filled()))
            }))
            .map_err(err)?
            .label("final score (full samples, finalists)")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], orange.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)
    })
}

/// The refinement per iteration: RMSE and scale, each divided by its final value, side by side
/// on linear axes; `finals` are the values they were divided by (for the titles).
pub fn iteration_series(
    rmse_relative: &[f64],
    scale_relative: &[f64],
    finals: (f64, f64),
    width: u32,
    height: u32,
) -> Result<RgbImage, PlotError> {
    render(width, height, |root| {
        let panels = root.split_evenly((1, 2));
        let specs = [
            (
                rmse_relative,
                format!("RMSE to the scan sample ÷ final ({} scan units)", figure(finals.0)),
                RGBColor(200, 40, 30),
            ),
            (scale_relative, format!("scale ÷ final ({})", figure(finals.1)), RGBColor(40, 130, 60)),
        ];
        for (area, (series, title, colour)) in panels.iter().zip(specs) {
            let points: Vec<(f64, f64)> =
                series.iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(k, &v)| (k as f64, v)).collect();
            let (lo, hi) = points.iter().fold((1.0f64, 1.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
            let pad = ((hi - lo) * 0.08).max(1e-4);
            let span = hi - lo + 2.0 * pad;
            let last = series.len().saturating_sub(1).max(1) as f64;
            let mut chart = ChartBuilder::on(area)
                .caption(title, (FONT, 16))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(0f64..last, (lo - pad)..(hi + pad))
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("refinement iteration")
                .y_desc("relative to the final value")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| tick(*v, label_step(span)))
                .label_style((FONT, 12))
                .axis_desc_style((FONT, 13))
                .draw()
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new([(0.0, 1.0), (last, 1.0)], BLACK.mix(0.4).stroke_width(1)))
                .map_err(err)?;
            chart.draw_series(LineSeries::new(points.iter().copied(), colour.stroke_width(2))).map_err(err)?;
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled()))).map_err(err)?;
        }
        Ok(())
    })
}

/// The number of distinct colours in `img` (up to `cap`): a blank chart has one.
pub fn distinct_colours(img: &RgbImage, cap: usize) -> usize {
    let mut seen = std::collections::HashSet::new();
    for p in img.pixels() {
        seen.insert(p.0);
        if seen.len() >= cap {
            break;
        }
    }
    seen.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn histogram() -> DistanceHistogram {
        let mut counts = vec![0; 60];
        counts[2] = 40;
        counts[3] = 25;
        counts[25] = 3;
        DistanceHistogram { bin_width: 0.05, counts, overflow: 4, threshold: 1.0 }
    }

    /// Pixels whose colour is (close to) `c`.
    fn count(img: &RgbImage, c: [u8; 3]) -> usize {
        img.pixels().filter(|p| p.0.iter().zip(c).all(|(a, b)| a.abs_diff(b) < 8)).count()
    }

    #[test]
    fn the_histogram_has_bars_a_threshold_line_and_text() {
        let img = distance_histogram(&histogram(), 640, 360).unwrap();
        assert!(count(&img, [60, 110, 180]) > 500, "bars drawn");
        assert!(count(&img, [255, 0, 0]) > 100, "the red threshold line");
        assert!(count(&img, [150, 150, 150]) > 50, "the overflow bar");
        // Anti-aliased glyphs give many grey levels: text was drawn.
        assert!(distinct_colours(&img, 1000) > 30);
    }

    #[test]
    fn candidate_and_iteration_charts_are_drawn() {
        let rows = vec![
            CandidateRow {
                coarse_score: 0.02,
                final_score: Some(0.03),
                chosen: true,
                rotation_from_chosen_deg: 0.0,
                scale_ratio: 1.0,
            },
            CandidateRow {
                coarse_score: 0.025,
                final_score: Some(0.05),
                chosen: false,
                rotation_from_chosen_deg: 180.0,
                scale_ratio: 1.0,
            },
            CandidateRow {
                coarse_score: 0.2,
                final_score: None,
                chosen: false,
                rotation_from_chosen_deg: 90.0,
                scale_ratio: 0.9,
            },
        ];
        let img = candidate_scores(&rows, 640, 320).unwrap();
        assert!(count(&img, [60, 110, 180]) > 500 && count(&img, [230, 140, 30]) > 300);
        let img = iteration_series(&[5.0, 2.0, 1.2, 1.0], &[0.8, 0.95, 1.0, 1.0], (1e-3, 2.5), 800, 300).unwrap();
        assert!(count(&img, [200, 40, 30]) > 100 && count(&img, [40, 130, 60]) > 100);
        assert!(distinct_colours(&img, 1000) > 30);
    }

    #[test]
    fn ticks_tell_neighbours_apart() {
        assert_eq!(tick(0.0, 0.01), "0");
        assert_eq!(tick(0.02, 0.011), "0.02");
        assert_eq!(tick(0.997, 0.001), "0.997");
        assert_eq!(tick(1000.0, 200.0), "1000");
        assert_eq!(figure(0.0123), "0.0123");
        assert_eq!(figure(12.34), "12.3");
        assert_eq!(figure(1.5e-5), "1.50e-5");
    }
}
