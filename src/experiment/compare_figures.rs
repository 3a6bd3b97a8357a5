//! The figures of a comparison, per world: goals reached by each variant
//! (bars) and the learning curves (success per block of navigations).

use std::path::Path;

use super::chart::{bar_chart_svg, write, LineChart, Series};
use super::compare::{WorldReport, CURVE_BLOCK};
use crate::error::Result;

const COLOURS: [&str; 8] = ["#1d3557", "#e63946", "#2a9d8f", "#f4a261", "#6a4c93", "#8d99ae", "#ffb703", "#023047"];

/// Writes `compare_<world>.svg` and `curve_<world>.svg` into `dir`.
pub fn write_world(dir: &Path, world: &str, r: &WorldReport) -> Result<()> {
    let bars: Vec<(String, f64)> = r.variants.iter().map(|v| (v.name.clone(), v.reached as f64)).collect();
    let title = format!(
        "{world}: goals reached of {} ({} seeds × {})",
        r.seeds.len() * r.navigations_per_seed,
        r.seeds.len(),
        r.navigations_per_seed
    );
    write(&dir.join(format!("compare_{world}.svg")), &bar_chart_svg(&title, "goals reached", &bars))?;
    let series = r
        .variants
        .iter()
        .zip(COLOURS.iter().cycle())
        .map(|(v, &colour)| Series {
            label: v.name.clone(),
            colour,
            points: v.curve.iter().map(|b| ((b.first + b.navigations / 2) as f64, Some(100.0 * b.success))).collect(),
        })
        .collect();
    let learning_end =
        r.variants.iter().flat_map(|v| v.curve.iter().filter(|b| b.learning).map(|b| b.first + CURVE_BLOCK - 1)).max();
    let chart = LineChart {
        title: format!("{world}: success per block of {CURVE_BLOCK} navigations"),
        x_label: "navigation".into(),
        y_label: "% reached".into(),
        series,
        markers: learning_end.map(|n| vec![(n as f64 + 0.5, "tests begin (learned)".to_string())]).unwrap_or_default(),
        y_range: Some((0.0, 105.0)),
    };
    write(&dir.join(format!("curve_{world}.svg")), &chart.to_svg())
}
