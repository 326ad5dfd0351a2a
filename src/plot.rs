//! Figures as PNG and SVG with plotters: line charts with shaded error bands, and bar charts.
//!
//! Text is drawn with the DejaVu Sans embedded from `static/fonts` (its licence beside it), so
//! figures look the same on every machine and need nothing from the system.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::Context;
use plotters::coord::Shift;
use plotters::element::ComposedElement;
use plotters::prelude::*;

/// The embedded font.
static FONT: &[u8] = include_bytes!("../static/fonts/DejaVuSans.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans is a valid font"));
    });
}

/// The colour of each method in every figure.
pub fn method_color(method: &str) -> RGBColor {
    match method {
        "rili" => RGBColor(31, 119, 180),
        "lili" => RGBColor(255, 127, 14),
        "sili" => RGBColor(44, 160, 44),
        "sac" => RGBColor(127, 127, 127),
        "oracle" => RGBColor(214, 39, 40),
        _ => RGBColor(148, 103, 189),
    }
}

/// The `i`-th of ten distinct colours, for lines that are not methods: matplotlib's tab10 with
/// grey first (for a baseline drawn first) and red last.
pub fn palette(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 10] = [
        RGBColor(127, 127, 127),
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(214, 39, 40),
    ];
    COLORS[i % COLORS.len()]
}

/// `c` halfway to white: the people's bars beside their robot's.
pub fn lighter(c: RGBColor) -> RGBColor {
    let half = |x: u8| ((u16::from(x) + 255) / 2) as u8;
    RGBColor(half(c.0), half(c.1), half(c.2))
}

/// The name of a method in figures.
pub fn method_label(method: &str) -> String {
    match method {
        "rili" => "RILI".into(),
        "lili" => "LILI".into(),
        "sili" => "SILI".into(),
        "sac" => "SAC".into(),
        "oracle" => "Oracle".into(),
        other => other.to_string(),
    }
}

/// One line of a line chart, with an optional band of ± `err` around it.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Half-width of the shaded band at each point (e.g. the standard error), if any.
    pub err: Option<Vec<f64>>,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// A dot at each point, for lines through a few points.
    pub markers: bool,
}

/// A horizontal reference line, dashed.
#[derive(Clone, Debug)]
pub struct Reference {
    /// Legend label.
    pub label: String,
    /// Height.
    pub y: f64,
    /// Colour.
    pub color: RGBColor,
}

/// A stroke between two points in pixels.
type Stroke = PathElement<(i32, i32)>;

/// A legend's sample of a dashed line, 24 pixels long from `at` and broken in the middle, so
/// that a dashed curve and a solid one of the same colour tell apart.
fn dashed_sample<DB: DrawingBackend>(
    at: (i32, i32),
    style: ShapeStyle,
) -> ComposedElement<(i32, i32), DB, Stroke, Stroke> {
    EmptyElement::at(at)
        + PathElement::new(vec![(0, 0), (9, 0)], style)
        + PathElement::new(vec![(15, 0), (24, 0)], style)
}

/// A line chart.
#[derive(Clone, Debug, Default)]
pub struct LineChart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis, with its unit.
    pub x_label: String,
    /// Label of the y axis, with its unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Dashed horizontal references.
    pub references: Vec<Reference>,
    /// Dotted vertical lines (where a partner changes, say).
    pub verticals: Vec<f64>,
}

/// A bar chart: for each category, one bar per group side by side, each with an error bar.
#[derive(Clone, Debug, Default)]
pub struct BarChart {
    /// Title above the plot.
    pub title: String,
    /// Label of the y axis, with its unit.
    pub y_label: String,
    /// The categories along x.
    pub categories: Vec<String>,
    /// Each group: label, colour, one value and one error per category (NaN: no bar).
    pub groups: Vec<(String, RGBColor, Vec<f64>, Vec<f64>)>,
}

/// Size of every figure in pixels (the SVG uses the same units).
pub const SIZE: (u32, u32) = (960, 600);

/// Pixels between a figure's edge and its chart, on every side.
const MARGIN: u32 = 16;

/// The caption's size: 24, or the largest below it at which `title` fits the figure's width
/// inside the margins (down to 12).
fn caption_size<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str) -> u32 {
    let fits = |size: u32| {
        root.estimate_text_size(title, &("sans-serif", size).into_text_style(root))
            .is_ok_and(|(w, _)| w + 2 * MARGIN <= SIZE.0)
    };
    (12..=24).rev().find(|&size| fits(size)).unwrap_or(12)
}

/// Writes `stem.png` and `stem.svg`; returns both paths.
fn both(
    stem: &Path,
    draw: impl Fn(DrawingArea<BitMapBackend, Shift>) -> anyhow::Result<()>,
    draw_svg: impl Fn(DrawingArea<SVGBackend, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<Vec<PathBuf>> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(BitMapBackend::new(&png, SIZE).into_drawing_area())
        .with_context(|| format!("drawing {}", png.display()))?;
    draw_svg(SVGBackend::new(&svg, SIZE).into_drawing_area())
        .with_context(|| format!("drawing {}", svg.display()))?;
    Ok(vec![png, svg])
}

/// Draws `chart` to `stem.png` and `stem.svg`.
pub fn line_chart(stem: &Path, chart: &LineChart) -> anyhow::Result<Vec<PathBuf>> {
    both(stem, |a| draw_lines(a, chart), |a| draw_lines(a, chart))
}

/// Draws `chart` to `stem.png` and `stem.svg`.
pub fn bar_chart(stem: &Path, chart: &BarChart) -> anyhow::Result<Vec<PathBuf>> {
    both(stem, |a| draw_bars(a, chart), |a| draw_bars(a, chart))
}

/// `chart` as an SVG document in memory (for a page).
pub fn line_chart_svg(chart: &LineChart) -> anyhow::Result<String> {
    svg_string(|a| draw_lines(a, chart))
}

/// `chart` as an SVG document in memory (for a page).
pub fn bar_chart_svg(chart: &BarChart) -> anyhow::Result<String> {
    svg_string(|a| draw_bars(a, chart))
}

fn svg_string(
    draw: impl Fn(DrawingArea<SVGBackend, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<String> {
    register_font();
    let mut svg = String::new();
    draw(SVGBackend::with_string(&mut svg, SIZE).into_drawing_area())?;
    Ok(svg)
}

fn err<E: std::error::Error + Send + Sync + 'static>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// The range of `values` with margins below and above, as shares of the range (a unit range
/// around a single value).
fn padded(values: impl Iterator<Item = f64>, below: f64, above: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = if hi > lo { hi - lo } else { 1.0 };
    (lo - span * below, hi + span * above)
}

/// Tick labels with as many decimals as a range of `span` needs.
fn tick(span: f64) -> impl Fn(&f64) -> String {
    let decimals = if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else {
        2
    };
    move |v| format!("{v:.decimals$}")
}

fn draw_lines<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, c: &LineChart) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let xs = c.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = padded(xs.chain(c.verticals.iter().copied()), 0.02, 0.02);
    let ys = c.series.iter().flat_map(|s| {
        let e = s.err.clone().unwrap_or_else(|| vec![0.0; s.points.len()]);
        s.points
            .iter()
            .zip(e)
            .flat_map(|(p, e)| [p.1 - e, p.1 + e])
            .collect::<Vec<_>>()
    });
    // Room above for the legend, which sits in the upper left.
    let (y0, y1) = padded(ys.chain(c.references.iter().map(|r| r.y)), 0.05, 0.35);
    let mut chart = ChartBuilder::on(&root)
        .caption(&c.title, ("sans-serif", caption_size(&root, &c.title)))
        .margin(MARGIN)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x0.max(0.0)..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(&c.x_label)
        .y_desc(&c.y_label)
        .x_label_formatter(&tick(x1 - x0))
        .y_label_formatter(&tick(y1 - y0))
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    for s in &c.series {
        if let Some(e) = &s.err {
            let mut band: Vec<(f64, f64)> = s
                .points
                .iter()
                .zip(e)
                .map(|(p, e)| (p.0, p.1 + e))
                .collect();
            band.extend(s.points.iter().zip(e).rev().map(|(p, e)| (p.0, p.1 - e)));
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    s.color.mix(0.2).filled(),
                )))
                .map_err(err)?;
        }
    }
    for &x in &c.verticals {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x, y0), (x, y1)],
                3,
                5,
                BLACK.mix(0.4).stroke_width(1),
            ))
            .map_err(err)?;
    }
    for r in &c.references {
        let color = r.color;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0.max(0.0), r.y), (x1, r.y)],
                8,
                6,
                color.stroke_width(2),
            ))
            .map_err(err)?
            .label(&r.label)
            .legend(move |at| dashed_sample(at, color.stroke_width(2)));
    }
    for s in &c.series {
        let color = s.color;
        let style = color.stroke_width(2);
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(s.points.clone(), 8, 6, style))
                .map_err(err)?
                .label(&s.label)
                .legend(move |at| dashed_sample(at, color.stroke_width(3)));
        } else {
            chart
                .draw_series(LineSeries::new(s.points.clone(), style))
                .map_err(err)?
                .label(&s.label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                });
        }
        if s.markers {
            chart
                .draw_series(s.points.iter().map(|&p| Circle::new(p, 5, color.filled())))
                .map_err(err)?;
        }
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

fn draw_bars<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, c: &BarChart) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let n = c.categories.len().max(1);
    let k = c.groups.len().max(1) as f64;
    let values = c.groups.iter().flat_map(|g| {
        g.2.iter()
            .zip(&g.3)
            .flat_map(|(v, e)| [v - e, v + e, 0.0])
            .collect::<Vec<_>>()
    });
    // Room for the legend where the bars are not: above positive bars, below negative ones.
    let values: Vec<f64> = values.collect();
    let negative = values.iter().filter(|v| v.is_finite()).all(|v| *v <= 0.0);
    let (y0, y1) = if negative {
        padded(values.into_iter(), 0.3, 0.05)
    } else {
        let (_, hi) = padded(values.into_iter(), 0.0, 0.35);
        (0.0, hi)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(&c.title, ("sans-serif", caption_size(&root, &c.title)))
        .margin(MARGIN)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, y0..y1)
        .map_err(err)?;
    let names = c.categories.clone();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(&c.y_label)
        .y_label_formatter(&tick(y1 - y0))
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    let width = 0.8 / k;
    for (g, (label, color, vals, errs)) in c.groups.iter().enumerate() {
        let color = *color;
        let left = |i: usize| i as f64 - 0.4 + g as f64 * width;
        let bars = vals
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(i, v)| {
                Rectangle::new(
                    [(left(i) + 0.01, 0.0), (left(i) + width - 0.01, *v)],
                    color.filled(),
                )
            });
        chart
            .draw_series(bars)
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], color.filled()));
        let whiskers = vals
            .iter()
            .zip(errs)
            .enumerate()
            .filter(|(_, (v, e))| v.is_finite() && **e > 0.0)
            .map(|(i, (v, e))| {
                let mid = left(i) + width / 2.0;
                PathElement::new(vec![(mid, v - e), (mid, v + e)], BLACK.stroke_width(2))
            });
        chart.draw_series(whiskers).map_err(err)?;
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .position(if negative {
            SeriesLabelPosition::LowerRight
        } else {
            SeriesLabelPosition::UpperRight
        })
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_chart_and_a_bar_chart_are_written_as_png_and_svg() {
        let dir = tempfile::tempdir().unwrap();
        let chart = LineChart {
            title: "Circle".into(),
            x_label: "interaction".into(),
            y_label: "reward per interaction".into(),
            series: vec![Series {
                label: "RILI".into(),
                color: method_color("rili"),
                points: vec![(50.0, -900.0), (150.0, -700.0), (250.0, -500.0)],
                err: Some(vec![30.0, 20.0, 10.0]),
                dashed: false,
                markers: false,
            }],
            references: vec![Reference {
                label: "greedy".into(),
                y: -215.0,
                color: BLACK,
            }],
            verticals: vec![100.0],
        };
        let files = line_chart(&dir.path().join("curve"), &chart).unwrap();
        let bars = BarChart {
            title: "Frozen".into(),
            y_label: "reward".into(),
            categories: vec!["1".into(), "2".into()],
            groups: vec![(
                "RILI".into(),
                method_color("rili"),
                vec![-300.0, -400.0],
                vec![10.0, 0.0],
            )],
        };
        let more = bar_chart(&dir.path().join("bars"), &bars).unwrap();
        for f in files.iter().chain(&more) {
            let bytes = std::fs::read(f).unwrap();
            assert!(bytes.len() > 1000, "{} is nearly empty", f.display());
        }
        let png = std::fs::read(&files[0]).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(&files[1]).unwrap();
        assert!(svg.contains("RILI") && svg.contains("reward per interaction"));
    }

    #[test]
    fn a_caption_too_long_for_the_width_is_drawn_smaller_and_a_short_one_at_24() {
        register_font();
        let mut svg = String::new();
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        assert_eq!(caption_size(&root, "Circle"), 24);
        let long = "Circle: final models frozen, 1000 interactions per dynamics \
                    (mean of 1–2 seeds of 3, ± standard error from 2)";
        let size = caption_size(&root, long);
        assert!(size < 24, "{size}");
        let at = |size: u32| {
            root.estimate_text_size(long, &("sans-serif", size).into_text_style(&root))
                .unwrap()
                .0
        };
        assert!(
            at(size) + 2 * MARGIN <= SIZE.0,
            "{} wide at {size}",
            at(size)
        );
        assert!(
            at(size + 1) + 32 > SIZE.0,
            "{size} is not the largest that fits"
        );
    }

    #[test]
    fn a_dashed_curve_has_a_broken_sample_in_the_legend_and_a_solid_one_an_unbroken() {
        let series = |label: &str, dashed| Series {
            label: label.into(),
            color: method_color("rili"),
            points: vec![(50.0, -900.0), (150.0, -700.0)],
            err: None,
            dashed,
            markers: false,
        };
        let chart = LineChart {
            series: vec![series("RILI paper", true), series("RILI fast", false)],
            references: vec![Reference {
                label: "greedy".into(),
                y: -800.0,
                color: BLACK,
            }],
            ..Default::default()
        };
        let svg = line_chart_svg(&chart).unwrap();
        // A dashed sample is two strokes from x to x + 24 with a gap between, a solid one a
        // single stroke: the reference and the dashed curve give a gap each.
        let strokes: Vec<(i32, i32)> = svg
            .split("<polyline")
            .skip(1)
            .filter_map(|tag| {
                let points = tag.split("points=\"").nth(1)?.split('"').next()?;
                let xs: Vec<i32> = points
                    .split_whitespace()
                    .map(|p| p.split(',').next().unwrap().parse().unwrap())
                    .collect();
                (xs.len() == 2).then(|| (xs[0], xs[1]))
            })
            .collect();
        let gaps: Vec<i32> = strokes
            .windows(2)
            .filter(|w| w[1].1 - w[0].0 == 24)
            .map(|w| w[1].0 - w[0].1)
            .collect();
        let solid = strokes.iter().filter(|(a, b)| b - a == 24).count();
        assert_eq!(
            (gaps.as_slice(), solid),
            ([6, 6].as_slice(), 1),
            "{strokes:?}"
        );
    }

    #[test]
    fn a_chart_with_nothing_to_show_yet_still_draws_its_axes() {
        let line = LineChart {
            x_label: "interaction in the block".into(),
            y_label: "final distance".into(),
            series: vec![Series {
                label: "RILI".into(),
                color: method_color("rili"),
                points: Vec::new(),
                err: None,
                dashed: false,
                markers: false,
            }],
            ..Default::default()
        };
        let svg = line_chart_svg(&line).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("interaction in the block"));
        let bars = BarChart {
            y_label: "picks".into(),
            groups: vec![("RILI".into(), method_color("rili"), Vec::new(), Vec::new())],
            ..Default::default()
        };
        assert!(bar_chart_svg(&bars).unwrap().contains("picks"));
    }
}
