//! The legend of a plot: a band below the plot area (never over the data), its entries in a grid of equal
//! cells, each a short solid or dashed line in the series' colour and its name.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::svg::{AXIS_TITLE_PT, FONT, LEGEND_PT};

/// One entry of a legend.
pub(super) struct LegendEntry {
    pub(super) name: String,
    pub(super) color: RGBColor,
    pub(super) dashed: bool,
}

/// Estimated width of `text` in pixels at `pt` (DejaVu Sans averages about 0.45 em per character; 0.5
/// leaves room for wider fonts).
fn text_width_px(text: &str, pt: u32) -> u32 {
    text.chars().count() as u32 * pt / 2
}

/// Legend layout: entries in a grid of equal cells, as many columns as fit the width.
fn legend_grid(names: &[&str], width_px: u32) -> (u32, u32, u32) {
    let longest = names
        .iter()
        .map(|n| text_width_px(n, LEGEND_PT))
        .max()
        .unwrap_or(0);
    let cell = (64 + longest).min(width_px.saturating_sub(24)).max(1);
    let cols = ((width_px.saturating_sub(24)) / cell).clamp(1, names.len().max(1) as u32);
    let rows = (names.len() as u32).div_ceil(cols);
    (cell, cols, rows)
}

const LEGEND_ROW_PX: u32 = LEGEND_PT * 17 / 10;

/// Splits off a legend band below the plot when there are at least two lines (one line needs none: the
/// title and the axis title say what it is). The band never covers data.
pub(super) fn split_legend<'a>(
    body: &DrawingArea<SVGBackend<'a>, Shift>,
    names: &[&str],
) -> (
    DrawingArea<SVGBackend<'a>, Shift>,
    Option<DrawingArea<SVGBackend<'a>, Shift>>,
) {
    if names.len() < 2 {
        return (body.clone(), None);
    }
    let (w, h) = body.dim_in_pixel();
    let (_, _, rows) = legend_grid(names, w);
    let band = (rows * LEGEND_ROW_PX + 22).min(h / 3);
    let (plot, legend) = body.split_vertically(h - band);
    (plot, Some(legend))
}

/// Draws the entries in the legend band.
pub(super) fn draw_legend(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    entries: &[LegendEntry],
) -> Result<(), DrawingAreaErrorKind<<SVGBackend<'static> as DrawingBackend>::ErrorType>> {
    let (w, h) = area.dim_in_pixel();
    let names: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
    let (cell, cols, rows) = legend_grid(&names, w);
    let row = LEGEND_ROW_PX as i32;
    let font = (FONT, LEGEND_PT).into_font().color(&BLACK);
    // Centred box around the grid.
    let grid_w = (cell * cols) as i32;
    let x0 = ((w as i32 - grid_w) / 2).max(4);
    let top = 6;
    area.draw(&Rectangle::new(
        [
            (x0 - 4, top),
            (
                x0 + grid_w + 4,
                (top + row * rows as i32 + 10).min(h as i32 - 1),
            ),
        ],
        RGBColor(170, 170, 170).stroke_width(1),
    ))?;
    for (i, e) in entries.iter().enumerate() {
        let (c, r) = ((i as u32 % cols) as i32, (i as u32 / cols) as i32);
        let x = x0 + 8 + c * cell as i32;
        let y = top + 5 + r * row + row / 2;
        let style = e.color.stroke_width(3);
        if e.dashed {
            for dx in [0, 16] {
                area.draw(&PathElement::new(
                    vec![(x + dx, y), (x + dx + 10, y)],
                    style,
                ))?;
            }
        } else {
            area.draw(&PathElement::new(vec![(x, y), (x + 30, y)], style))?;
        }
        area.draw(&Text::new(
            e.name.clone(),
            (x + 40, y - (LEGEND_PT as i32) / 2),
            font.clone(),
        ))?;
    }
    Ok(())
}

/// A grey note in the middle of an empty plot ("no samples").
pub(super) fn note(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    text: &str,
) -> Result<(), DrawingAreaErrorKind<<SVGBackend<'static> as DrawingBackend>::ErrorType>> {
    let (w, h) = area.dim_in_pixel();
    area.draw(&Text::new(
        text.to_owned(),
        (w as i32 / 2 - 60, h as i32 / 2),
        (FONT, AXIS_TITLE_PT)
            .into_font()
            .color(&RGBColor(120, 120, 120)),
    ))
}
