//! Plots (docs/DESIGN.md section 5): the SVG line-plot engine ([`svg`]) and its legend ([`legend`]), the seed
//! paper's figures of a run ([`figures`]) and the benches' latency plots ([`latency`]).

pub mod figures;
pub mod latency;
mod legend;
pub mod svg;

pub use figures::write_run_figures;
pub use latency::{plot_latency_histogram, plot_latency_percentiles};
pub use svg::plot_time_series;
