//! The look of every chart: fonts, ink and grid colours, the one series palette, axis and
//! legend styling. Shared by the report's plots and the sweep's plots.
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::CoordTranslate;
use plotters::prelude::*;

/// Plotters' errors as text (a plot that fails is shown as a note, never a panic).
pub(crate) fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub(crate) const FONT: &str = "sans-serif";
pub(crate) const INK: RGBColor = RGBColor(40, 44, 52);
pub(crate) const GRID: RGBColor = RGBColor(225, 228, 234);
pub(crate) const GRID_BOLD: RGBColor = RGBColor(200, 204, 212);
/// Tableau-10: distinct and print-friendly; beyond ten drones, golden-angle hues.
pub(crate) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
    RGBColor(214, 39, 40),
];

/// Separation losses and the `r_min` line.
pub(crate) const DANGER: RGBColor = RGBColor(214, 39, 40);

/// A point marker: with the colour, it tells the policies apart in greyscale print too.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// ●
    Circle,
    /// ■
    Square,
    /// ▲
    Triangle,
    /// ◆
    Diamond,
    /// ×
    Cross,
}

const MARKERS: [Marker; 5] = [
    Marker::Circle,
    Marker::Square,
    Marker::Triangle,
    Marker::Diamond,
    Marker::Cross,
];

/// Every built-in policy's palette slot, so that a policy has the same colour and marker
/// in every figure of every sweep (a slot past the palette is [`drone_color`]'s hue). Slot 5
/// is for the first user policy (the next ones take golden-angle hues); slot 9 (red) is
/// [`DANGER`]'s.
pub(crate) const POLICY_SLOTS: [(&str, usize); 9] = [
    ("orca-alpha", 0),
    ("vr-orca", 1),
    ("bvc", 2),
    ("bvc-robust", 6),
    ("orca-tracked", 3),
    ("orca-zero", 4),
    ("fixed-compute", 7),
    // Past the palette: the first golden-angle hue, which no user policy takes (the first
    // takes slot 5, the next ones the hues after this one).
    ("fixed-delay", 10),
    ("straight", 8),
];

/// The colour and marker of `policy`: a built-in policy's own; a user policy's from its
/// position in `user_policies` (the sweep's non-built-in policies in order of appearance;
/// a name not in it takes the slot after them).
pub fn policy_style(policy: &str, user_policies: &[String]) -> (RGBColor, Marker) {
    if let Some((_, slot)) = POLICY_SLOTS.iter().find(|(n, _)| *n == policy) {
        return (drone_color(*slot), MARKERS[*slot % MARKERS.len()]);
    }
    let k = user_policies
        .iter()
        .position(|u| u == policy)
        .unwrap_or(user_policies.len());
    let colour = match k {
        0 => PALETTE[5],
        _ => drone_color(PALETTE.len() + k),
    };
    (colour, MARKERS[(k + 1) % MARKERS.len()])
}

/// The colour of drone `i`.
pub(crate) fn drone_color(i: usize) -> RGBColor {
    if i < PALETTE.len() {
        PALETTE[i]
    } else {
        let h = (i as f64 * 0.618_033_988_75).fract();
        hsl_to_rgb(h, 0.65, 0.45)
    }
}

fn hsl_to_rgb(h: f64, s: f64, l: f64) -> RGBColor {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = h * 6.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let to = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    RGBColor(to(r), to(g), to(b))
}

/// `#rrggbb` of a colour, for the HTML legend.
pub(crate) fn css(c: RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// Plotters' SVG made inline-friendly: no namespace URL (inline SVG in HTML needs none),
/// scalable to the column width.
pub(crate) fn finish(svg: String) -> String {
    svg.replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1)
        .replacen("<svg ", "<svg class=\"plot\" role=\"img\" ", 1)
}

pub(crate) fn style_mesh<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    x_desc: &str,
    y_desc: &str,
    x_fmt: &dyn Fn(&X::ValueType) -> String,
    y_fmt: &dyn Fn(&Y::ValueType) -> String,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: Ranged + ValueFormatter<<X as Ranged>::ValueType>,
    Y: Ranged + ValueFormatter<<Y as Ranged>::ValueType>,
    X::ValueType: std::fmt::Debug,
    Y::ValueType: std::fmt::Debug,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(x_fmt)
        .y_label_formatter(y_fmt)
        .label_style((FONT, 13).into_font().color(&INK))
        .axis_desc_style((FONT, 14).into_font().color(&INK))
        .axis_style(INK.mix(0.8))
        .bold_line_style(GRID_BOLD.mix(0.7))
        .light_line_style(GRID.mix(0.6))
        .x_labels(8)
        .y_labels(7)
        .draw()
        .map_err(err)
}

/// A legend entry: a short line in the series' colour.
pub(crate) fn legend_line(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
}

/// Draws the series legend at `position`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.9))
        .border_style(GRID_BOLD)
        .label_font((FONT, 13).into_font().color(&INK))
        .draw()
        .map_err(err)
}
