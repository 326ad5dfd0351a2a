//! The figures of a study's analysis, drawn from the data its tests use (the participants with
//! both robots complete): the paper's measure per participant under each robot, the measure by
//! interaction within a block, and for blocks the Block Frequency of people and robots.

use std::path::{Path, PathBuf};

use super::{Measure, StudyData};
use crate::plot::{BarChart, LineChart, Series, lighter, method_color, method_label};
use crate::study::{Game, ROBOTS};

/// A chart of an analysis.
#[derive(Clone, Debug)]
pub enum Chart {
    /// A curve per robot.
    Line(LineChart),
    /// Bars per robot.
    Bars(BarChart),
}

impl Chart {
    /// The title above the chart.
    pub fn title(&self) -> &str {
        match self {
            Chart::Line(c) => &c.title,
            Chart::Bars(c) => &c.title,
        }
    }

    /// The chart as an SVG document in memory.
    pub fn svg(&self) -> anyhow::Result<String> {
        match self {
            Chart::Line(c) => crate::plot::line_chart_svg(c),
            Chart::Bars(c) => crate::plot::bar_chart_svg(c),
        }
    }
}

impl Figure {
    /// Writes the figure as `dir/{name}.png` and `dir/{name}.svg`; returns the two paths.
    pub fn write(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        let stem = dir.join(&self.name);
        match &self.chart {
            Chart::Line(c) => crate::plot::line_chart(&stem, c),
            Chart::Bars(c) => crate::plot::bar_chart(&stem, c),
        }
    }
}

/// One figure: the stem of its files, and its chart.
#[derive(Clone, Debug)]
pub struct Figure {
    /// The stem of its files (`tag-times-caught` and so on).
    pub name: String,
    /// The chart, with its title.
    pub chart: Chart,
}

/// The paper's measure per participant (Times Caught, Matching Blocks) and the measure by
/// interaction (Distance, Matching Blocks) of each game.
fn measures(game: Game) -> (Measure, Measure) {
    match game {
        Game::Tag => (Measure::TimesCaught, Measure::Distance),
        Game::Blocks => (Measure::MatchingBlocks, Measure::MatchingBlocks),
    }
}

/// The figures of `data`, in the paper's order.
pub fn of(data: &StudyData) -> Vec<Figure> {
    let game = data.game;
    let (each, curve) = measures(game);
    let n = data.interactions_per_method;
    let mut out = Vec::new();

    let (rili, lili) = data.per_participant.get(&each).cloned().unwrap_or_default();
    let people = rili.len().max(lili.len());
    out.push(Figure {
        name: format!("{game}-{}", each.key().replace('_', "-")),
        chart: Chart::Bars(BarChart {
            title: format!(
                "{}: {} per participant (of {n} per robot)",
                title(game),
                each.name()
            ),
            y_label: each.name().to_lowercase(),
            categories: (1..=people).map(|i| i.to_string()).collect(),
            groups: ROBOTS
                .iter()
                .zip([rili, lili])
                .map(|(m, values)| {
                    let errs = vec![0.0; values.len()];
                    (method_label(m.name()), method_color(m.name()), values, errs)
                })
                .collect(),
        }),
    });

    let pairs = data.per_index.pairs(curve);
    let series = ROBOTS
        .iter()
        .enumerate()
        .map(|(i, m)| Series {
            label: method_label(m.name()),
            color: method_color(m.name()),
            points: pairs
                .iter()
                .map(|&(k, r, l)| (k as f64, if i == 0 { r } else { l }))
                .collect(),
            err: None,
            dashed: false,
            markers: false,
        })
        .collect();
    out.push(Figure {
        name: format!("{game}-{}-by-interaction", curve.key().replace('_', "-")),
        chart: Chart::Line(LineChart {
            title: format!(
                "{}: {} by interaction (mean of {} participants)",
                title(game),
                curve.name(),
                data.completed
            ),
            x_label: "interaction in the block".into(),
            y_label: match curve {
                Measure::Distance => "final distance (circle radius 1)".into(),
                _ => format!("share of participants, {}", curve.name().to_lowercase()),
            },
            series,
            ..LineChart::default()
        }),
    });

    if game == Game::Blocks {
        let share = |counts: &[u64]| -> Vec<f64> {
            let total = counts.iter().sum::<u64>().max(1) as f64;
            counts.iter().map(|&c| c as f64 / total).collect()
        };
        let f = &data.block_frequency;
        let mut groups = Vec::new();
        for (m, counts) in ROBOTS.iter().zip([&f.rili, &f.lili]) {
            let (label, color) = (method_label(m.name()), method_color(m.name()));
            let blocks = counts.participant.len();
            groups.push((
                format!("people with {label}"),
                lighter(color),
                share(&counts.participant),
                vec![0.0; blocks],
            ));
            groups.push((
                format!("{label} picks"),
                color,
                share(&counts.robot),
                vec![0.0; blocks],
            ));
        }
        out.push(Figure {
            name: "blocks-frequency".into(),
            chart: Chart::Bars(BarChart {
                title: format!("Blocks: Block Frequency ({} participants)", data.completed),
                y_label: "share of picks".into(),
                // Numbered as the participants' page and the dashboard number them (1 to 5).
                categories: (1..=f.rili.participant.len())
                    .map(|b| format!("block {b}"))
                    .collect(),
                groups,
            }),
        });
    }
    out
}

fn title(game: Game) -> &'static str {
    match game {
        Game::Tag => "Tag",
        Game::Blocks => "Blocks",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figures_show_each_robots_values_as_the_tests_see_them() {
        let mut data = StudyData::new("tag", Game::Tag, 4, true);
        data.add_participant(&[(Measure::TimesCaught, Some(3.0), Some(1.0))]);
        data.add_participant(&[(Measure::TimesCaught, Some(2.0), Some(2.0))]);
        let figures = of(&data);
        assert_eq!(figures.len(), 2, "tag: per participant and by interaction");
        assert_eq!(figures[0].name, "tag-times-caught");
        let Chart::Bars(bars) = &figures[0].chart else {
            panic!("bars first")
        };
        assert_eq!(bars.categories, ["1", "2"]);
        assert_eq!(bars.groups[0].0, "RILI");
        assert_eq!(bars.groups[0].2, [3.0, 2.0]);
        assert_eq!(bars.groups[1].2, [1.0, 2.0]);
        let blocks = of(&StudyData::new("blocks", Game::Blocks, 30, true));
        assert_eq!(
            blocks.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
            [
                "blocks-matching-blocks",
                "blocks-matching-blocks-by-interaction",
                "blocks-frequency"
            ]
        );
    }
}
