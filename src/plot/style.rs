//! Shared look: fonts, colors, the sequential color map and a color bar.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::DrawResult;

/// The embedded font's family (see [`super::register_fonts`]).
pub const FAMILY: &str = "sans-serif";

/// Body text (axis labels, ticks, legends).
pub fn text(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().into()
}

/// Panel captions.
pub fn caption(size: u32) -> TextStyle<'static> {
    (FAMILY, size)
        .into_font()
        .style(plotters::style::FontStyle::Bold)
        .into()
}

/// Risk-averse selections and policies (κ > 0).
pub const AVERSE: RGBColor = RGBColor(0, 130, 60);
/// Risk-seeking selections and policies (κ < 0).
pub const SEEKING: RGBColor = RGBColor(200, 30, 40);
/// Model predictions.
pub const MODEL: RGBColor = RGBColor(30, 90, 200);
/// The truth.
pub const TRUTH: RGBColor = RGBColor(90, 90, 90);

/// A color for risk attitude κ: green averse, red seeking, blue neutral.
pub fn kappa_color(kappa: f64) -> RGBColor {
    if kappa > 0.0 {
        AVERSE
    } else if kappa < 0.0 {
        SEEKING
    } else {
        MODEL
    }
}

/// Distinct colors for several curves of one panel.
pub fn series_color(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    COLORS[i % COLORS.len()]
}

/// Viridis, sampled at nine points and interpolated linearly: `h ∈ [0, 1]`
/// (clamped) from dark blue (low) to yellow (high).
pub fn viridis(h: f64) -> RGBColor {
    const ANCHORS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 45, 123),
        (59, 82, 139),
        (44, 114, 142),
        (33, 145, 140),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let h = if h.is_finite() {
        h.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = h * (ANCHORS.len() - 1) as f64;
    let i = (s.floor() as usize).min(ANCHORS.len() - 2);
    let f = s - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The range of `values` (finite ones), widened when it is a single value.
pub fn range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo <= f64::EPSILON * lo.abs().max(1.0) {
        (lo - 0.5 * lo.abs().max(1e-3), hi + 0.5 * hi.abs().max(1e-3))
    } else {
        (lo, hi)
    }
}

/// `(lo, hi)` padded by `fraction` of its width on both sides.
pub fn pad((lo, hi): (f64, f64), fraction: f64) -> (f64, f64) {
    let w = hi - lo;
    (lo - fraction * w, hi + fraction * w)
}

/// A vertical color bar of [`viridis`] over `(lo, hi)`, labelled `label`.
pub fn color_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (lo, hi): (f64, f64),
    label: &str,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(55)
        .margin_left(5)
        .margin_right(20)
        .set_label_area_size(LabelAreaPosition::Right, 70)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_desc(label)
        .y_labels(6)
        .y_label_formatter(&|v| format!("{v:.3}"))
        .label_style(text(13))
        .axis_desc_style(text(14))
        .draw()?;
    const STEPS: usize = 100;
    let h = (hi - lo) / STEPS as f64;
    chart.draw_series((0..STEPS).map(|i| {
        let y0 = lo + h * i as f64;
        Rectangle::new(
            [(0.0, y0), (1.0, y0 + h)],
            viridis((i as f64 + 0.5) / STEPS as f64).filled(),
        )
    }))?;
    Ok(())
}
