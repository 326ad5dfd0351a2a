//! Statistics for the studies: the Wilcoxon signed-rank test and the analysis of a study.

pub mod bound;
pub mod summary;
pub mod wilcoxon;
