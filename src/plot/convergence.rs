//! Convergence of any run: every trial's cost, the best cost observed so
//! far, and the best *predicted* cost so far, i.e. `min_{i ≤ n} E[Ĵ(θ_i)]`
//! under the run's final `model.json` (eq. 9): the best policy among those
//! tried by trial n, as the final model judges it. Observed minima of a
//! noisy cost are biased low by lucky draws; the predicted curve is not.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{self, MODEL};
use super::{table, DrawResult, Figure, PlotError, RunFiles};

/// One trial's row.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub iteration: usize,
    pub phase: String,
    pub cost: f64,
    pub best_observed: f64,
    pub predicted: f64,
    pub best_predicted: f64,
}

/// The figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Convergence {
    pub title: String,
    pub steps: Vec<Step>,
}

/// Reads a run folder (`evaluations.csv`, `model.json`).
pub fn load(dir: &Path) -> Result<Convergence, PlotError> {
    let run = RunFiles::load(dir)?;
    let (x, y) = run.trials()?;
    if y.is_empty() {
        return Err(PlotError::Data {
            path: run.evaluations.path().display().to_string(),
            message: "no trials".to_owned(),
        });
    }
    let phases = run.evaluations.strings("phase")?;
    let iterations = run.evaluations.numbers("iteration")?;
    let mut best_observed = f64::INFINITY;
    let mut best_predicted = f64::INFINITY;
    let steps = x
        .iter()
        .zip(&y)
        .zip(phases)
        .zip(iterations)
        .map(|(((theta, &cost), phase), iteration)| {
            let predicted = run.model.predict(theta).mean;
            best_observed = best_observed.min(cost);
            best_predicted = best_predicted.min(predicted);
            Step {
                iteration: iteration as usize,
                phase,
                cost,
                best_observed,
                predicted,
                best_predicted,
            }
        })
        .collect();
    let title = dir.display().to_string();
    Ok(Convergence { title, steps })
}

impl Convergence {
    /// `iteration,phase,cost,best_observed,predicted,best_predicted`.
    pub fn write_csv(&self, path: &Path) -> Result<(), PlotError> {
        let rows: Vec<Vec<String>> = self
            .steps
            .iter()
            .map(|s| {
                let mut r = vec![s.iteration.to_string(), s.phase.clone()];
                r.extend(table::row(&[
                    s.cost,
                    s.best_observed,
                    s.predicted,
                    s.best_predicted,
                ]));
                r
            })
            .collect();
        table::write(
            path,
            &[
                "iteration",
                "phase",
                "cost",
                "best_observed",
                "predicted",
                "best_predicted",
            ],
            &rows,
        )
    }
}

impl Figure for Convergence {
    fn size(&self) -> (u32, u32) {
        (800, 500)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let n = self.steps.len() as f64;
        let y = style::pad(
            style::range(self.steps.iter().flat_map(|s| [s.cost, s.best_predicted])),
            0.05,
        );
        let mut chart = ChartBuilder::on(root)
            .caption(format!("convergence of {}", self.title), style::caption(18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.5..n + 0.5, y.0..y.1)?;
        chart
            .configure_mesh()
            .x_desc("trial")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_desc("cost")
            .label_style(style::text(14))
            .axis_desc_style(style::text(16))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        let mut start = 0;
        let mut shade = false;
        while start < self.steps.len() {
            let phase = &self.steps[start].phase;
            let end = self.steps[start..]
                .iter()
                .position(|s| &s.phase != phase)
                .map_or(self.steps.len(), |k| start + k);
            if shade {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(start as f64 + 0.5, y.0), (end as f64 + 0.5, y.1)],
                    BLACK.mix(0.05).filled(),
                )))?;
            }
            chart.draw_series(std::iter::once(Text::new(
                phase.clone(),
                (start as f64 + 0.7, y.0 + 0.04 * (y.1 - y.0)),
                style::text(13),
            )))?;
            shade = !shade;
            start = end;
        }
        chart
            .draw_series(
                self.steps
                    .iter()
                    .map(|s| Circle::new((s.iteration as f64, s.cost), 3, BLACK.mix(0.5).filled())),
            )?
            .label("trial cost")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.mix(0.5).filled()));
        chart
            .draw_series(LineSeries::new(
                self.steps
                    .iter()
                    .map(|s| (s.iteration as f64, s.best_observed)),
                BLACK.stroke_width(2),
            ))?
            .label("best observed cost")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(
                self.steps
                    .iter()
                    .map(|s| (s.iteration as f64, s.best_predicted)),
                MODEL.stroke_width(2),
            ))?
            .label("best predicted mean (final model)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], MODEL.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(style::text(13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()?;
        Ok(())
    }
}

/// The convergence plot end to end: `<stem>.csv`, `<stem>.png`, `<stem>.svg`.
pub fn run(dir: &Path, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let figure = load(dir)?;
    let csv = stem.with_extension("csv");
    figure.write_csv(&csv)?;
    let mut files = vec![csv];
    files.extend(super::render(&figure, stem)?);
    Ok(files)
}
