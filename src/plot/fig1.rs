//! Fig. 1: the 1-D synthetic cost. One panel per run (standard BO with the
//! homoscedastic GP, VBO with the VHGP), each showing the run's cost
//! samples, the true mean ± 2 std, the predicted mean ± 2 predicted std
//! (`√V[Ĵ*]`, eq. 9-10: model uncertainty plus the noise) and the CB (eq. 19)
//! selections of `selections.csv` (κ = ±1.5 in the paper's scenario).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{self, kappa_color, MODEL, TRUTH};
use super::{table, DrawResult, Figure, PlotError, RunFiles, Selected};
use crate::objective::Truth;
use crate::scenario::Scenario;

/// Points of the curves across the parameter's box.
const CURVE_POINTS: usize = 201;

/// One run's panel.
#[derive(Debug, Clone)]
pub struct Panel {
    pub label: String,
    /// (x, cost) of every trial.
    pub samples: Vec<(f64, f64)>,
    /// (x, predicted mean, predicted std) across the box.
    pub prediction: Vec<(f64, f64, f64)>,
    pub selections: Vec<Selected>,
}

/// The whole figure.
#[derive(Debug, Clone)]
pub struct Fig1 {
    pub parameter: String,
    pub bounds: (f64, f64),
    /// (x, true mean, true std), when the objective knows its truth.
    pub truth: Vec<(f64, f64, f64)>,
    pub panels: Vec<Panel>,
}

/// Reads each `(label, run folder)` and evaluates the truth of `scenario`'s
/// objective; every run must have one parameter.
pub fn load(scenario: &Path, runs: &[(String, PathBuf)]) -> Result<Fig1, PlotError> {
    let scenario = Scenario::load(scenario)?;
    let objective = scenario.objective();
    let [parameter] = scenario.space().parameters() else {
        return Err(PlotError::Input(format!(
            "fig1 draws a 1-D cost; scenario {:?} has {} parameters",
            scenario.name(),
            scenario.space().dim()
        )));
    };
    if runs.is_empty() {
        return Err(PlotError::Input("fig1 needs at least one --run".to_owned()));
    }
    let bounds = (parameter.low, parameter.high);
    let xs: Vec<f64> = (0..CURVE_POINTS)
        .map(|i| bounds.0 + (bounds.1 - bounds.0) * i as f64 / (CURVE_POINTS - 1) as f64)
        .collect();
    let truth = xs
        .iter()
        .filter_map(|&x| {
            objective
                .truth(&[x])
                .map(|Truth { mean, std }| (x, mean, std))
        })
        .collect();
    let panels = runs
        .iter()
        .map(|(label, dir)| {
            let run = RunFiles::load(dir)?;
            if run.model.parameters() != [parameter.name.clone()] {
                return Err(PlotError::Input(format!(
                    "{}: the model's parameters {:?} are not the scenario's [{:?}]",
                    dir.display(),
                    run.model.parameters(),
                    parameter.name
                )));
            }
            let (x, y) = run.trials()?;
            let prediction = xs
                .iter()
                .map(|&v| {
                    let p = run.model.predict(&[v]);
                    (v, p.mean, p.std)
                })
                .collect();
            Ok(Panel {
                label: label.clone(),
                samples: x.iter().map(|p| p[0]).zip(y).collect(),
                prediction,
                selections: run.selections,
            })
        })
        .collect::<Result<Vec<_>, PlotError>>()?;
    Ok(Fig1 {
        parameter: parameter.name.clone(),
        bounds,
        truth,
        panels,
    })
}

impl Fig1 {
    /// The numbers behind the curves: `x`, `true_mean`, `true_std`, then
    /// `<label>_mean`, `<label>_std` per panel; one row per curve point.
    pub fn write_csv(&self, path: &Path) -> Result<(), PlotError> {
        let mut header = vec![
            self.parameter.clone(),
            "true_mean".to_owned(),
            "true_std".to_owned(),
        ];
        for p in &self.panels {
            header.push(format!("{}_mean", p.label));
            header.push(format!("{}_std", p.label));
        }
        let n = self.panels.first().map_or(0, |p| p.prediction.len());
        let rows: Vec<Vec<String>> = (0..n)
            .map(|i| {
                let x = self.panels[0].prediction[i].0;
                let (m, s) = self
                    .truth
                    .get(i)
                    .map_or((f64::NAN, f64::NAN), |t| (t.1, t.2));
                let mut r = vec![x, m, s];
                for p in &self.panels {
                    r.push(p.prediction[i].1);
                    r.push(p.prediction[i].2);
                }
                table::row(&r)
            })
            .collect();
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        table::write(path, &header, &rows)
    }

    fn y_range(&self) -> (f64, f64) {
        let truth = self
            .truth
            .iter()
            .flat_map(|&(_, m, s)| [m - 2.0 * s, m + 2.0 * s]);
        let samples = self
            .panels
            .iter()
            .flat_map(|p| p.samples.iter().map(|s| s.1));
        let predicted = self.panels.iter().flat_map(|p| {
            p.prediction
                .iter()
                .flat_map(|&(_, m, s)| [m - 2.0 * s, m + 2.0 * s])
        });
        style::pad(style::range(truth.chain(samples).chain(predicted)), 0.05)
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        panel: &Panel,
        y: (f64, f64),
    ) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.label, style::caption(20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(self.bounds.0..self.bounds.1, y.0..y.1)?;
        chart
            .configure_mesh()
            .x_desc(self.parameter.as_str())
            .y_desc("cost")
            .label_style(style::text(14))
            .axis_desc_style(style::text(16))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        if !self.truth.is_empty() {
            let band = band(self.truth.iter().copied());
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    TRUTH.mix(0.18).filled(),
                )))?
                .label("true mean ± 2 std")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], TRUTH.mix(0.3).filled())
                });
            chart.draw_series(DashedLineSeries::new(
                self.truth.iter().map(|&(x, m, _)| (x, m)),
                8,
                5,
                TRUTH.stroke_width(2),
            ))?;
        }
        let band = band(panel.prediction.iter().copied());
        chart
            .draw_series(std::iter::once(Polygon::new(band, MODEL.mix(0.2).filled())))?
            .label("predicted mean ± 2 predicted std")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], MODEL.mix(0.35).filled())
            });
        chart.draw_series(LineSeries::new(
            panel.prediction.iter().map(|&(x, m, _)| (x, m)),
            MODEL.stroke_width(2),
        ))?;
        chart
            .draw_series(
                panel
                    .samples
                    .iter()
                    .map(|&(x, c)| Circle::new((x, c), 3, BLACK.filled())),
            )?
            .label("cost samples")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
        for s in &panel.selections {
            let color = kappa_color(s.kappa);
            let x = s.theta[0];
            chart.draw_series(DashedLineSeries::new(
                [(x, y.0), (x, y.1)],
                6,
                4,
                color.mix(0.7).stroke_width(1),
            ))?;
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (x, s.mean),
                    9,
                    color.filled(),
                )))?
                .label(format!("CB κ = {:+} at {x:.3}", s.kappa))
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 7, color.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(style::text(13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()?;
        Ok(())
    }
}

/// The closed outline of `m ± 2 s`: upper edge left to right, lower edge back.
fn band(points: impl Iterator<Item = (f64, f64, f64)> + Clone) -> Vec<(f64, f64)> {
    let upper: Vec<(f64, f64)> = points.clone().map(|(x, m, s)| (x, m + 2.0 * s)).collect();
    let mut lower: Vec<(f64, f64)> = points.map(|(x, m, s)| (x, m - 2.0 * s)).collect();
    lower.reverse();
    upper.into_iter().chain(lower).collect()
}

impl Figure for Fig1 {
    fn size(&self) -> (u32, u32) {
        (600 * self.panels.len().max(1) as u32, 480)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let y = self.y_range();
        let areas = root.split_evenly((1, self.panels.len().max(1)));
        for (area, panel) in areas.iter().zip(&self.panels) {
            self.draw_panel(area, panel, y)?;
        }
        Ok(())
    }
}

/// Fig. 1 end to end: `<stem>.csv`, `<stem>.png`, `<stem>.svg`.
pub fn run(
    scenario: &Path,
    runs: &[(String, PathBuf)],
    stem: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    let figure = load(scenario, runs)?;
    let csv = stem.with_extension("csv");
    figure.write_csv(&csv)?;
    let mut files = vec![csv];
    files.extend(super::render(&figure, stem)?);
    Ok(files)
}
