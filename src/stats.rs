//! Statistics for the studies: the Wilcoxon signed-rank test (more to come).

pub mod wilcoxon;
