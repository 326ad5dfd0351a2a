//! The Wilcoxon signed-rank test on paired samples, matching `scipy.stats.wilcoxon`'s defaults.

use std::f64::consts::FRAC_1_SQRT_2;

use serde::Serialize;

/// The convention of [`wilcoxon`], for outputs to state next to the numbers.
pub const CONVENTION: &str = "Wilcoxon signed-rank test on d = x - y, two-sided; zero \
    differences dropped (zero_method=\"wilcox\"); average ranks for ties with the tie-corrected \
    variance; no continuity correction; Z from the normal approximation of min(W+, W-), so \
    Z <= 0; exact p only for n <= 50 without ties or zeros; r = |Z| / sqrt(n). Matches \
    scipy.stats.wilcoxon's defaults.";

/// The largest number of non-zero pairs for which the exact p-value is computed.
pub const EXACT_MAX_N: usize = 50;

/// The result of a Wilcoxon signed-rank test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Wilcoxon {
    /// Number of non-zero differences (zero differences are dropped).
    pub n: usize,
    /// Sum of the ranks of |d| over the positive differences.
    pub w_plus: f64,
    /// Sum of the ranks of |d| over the negative differences.
    pub w_minus: f64,
    /// min(W+, W-).
    pub statistic: f64,
    /// (statistic - n(n+1)/4) / sd with the tie-corrected sd; never positive.
    pub z: f64,
    /// Two-sided p from the exact null distribution; `None` with ties, zeros or n > 50.
    pub p_exact: Option<f64>,
    /// Two-sided p from the normal approximation, 2 Φ(Z).
    pub p_approx: f64,
    /// Effect size r = |Z| / sqrt(n).
    pub effect_size_r: f64,
}

/// Why the test cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WilcoxonError {
    /// The two samples are not paired.
    #[error("x has {x} values and y has {y}: paired samples must have the same length")]
    LengthMismatch { x: usize, y: usize },
    /// A value is NaN or infinite (`row` counts from 1).
    #[error("row {row}: {column} = {value} is not a finite number")]
    NonFinite {
        row: usize,
        column: &'static str,
        value: f64,
    },
    /// Every difference is zero (or there are none), so nothing is left to rank.
    #[error(
        "no non-zero differences among {pairs} pairs: the test needs at least 1 pair with x != y"
    )]
    NoNonZeroDifferences { pairs: usize },
}

/// The test on paired samples, d = x - y.
pub fn wilcoxon(x: &[f64], y: &[f64]) -> Result<Wilcoxon, WilcoxonError> {
    if x.len() != y.len() {
        return Err(WilcoxonError::LengthMismatch {
            x: x.len(),
            y: y.len(),
        });
    }
    let mut d = Vec::with_capacity(x.len());
    for (i, (&a, &b)) in x.iter().zip(y).enumerate() {
        for (column, value) in [("x", a), ("y", b), ("x - y", a - b)] {
            if !value.is_finite() {
                return Err(WilcoxonError::NonFinite {
                    row: i + 1,
                    column,
                    value,
                });
            }
        }
        d.push(a - b);
    }
    wilcoxon_diffs(&d)
}

/// The test on the differences themselves.
pub fn wilcoxon_diffs(d: &[f64]) -> Result<Wilcoxon, WilcoxonError> {
    if let Some(i) = d.iter().position(|v| !v.is_finite()) {
        return Err(WilcoxonError::NonFinite {
            row: i + 1,
            column: "d",
            value: d[i],
        });
    }
    let nonzero: Vec<f64> = d.iter().copied().filter(|&v| v != 0.0).collect();
    let n = nonzero.len();
    if n == 0 {
        return Err(WilcoxonError::NoNonZeroDifferences { pairs: d.len() });
    }
    let magnitudes: Vec<f64> = nonzero.iter().map(|v| v.abs()).collect();
    let (ranks, tie_term) = average_ranks(&magnitudes);
    let (mut w_plus, mut w_minus) = (0.0, 0.0);
    for (&v, &r) in nonzero.iter().zip(&ranks) {
        if v > 0.0 {
            w_plus += r;
        } else {
            w_minus += r;
        }
    }
    let statistic = f64::min(w_plus, w_minus);

    // As SciPy: the variance is (n(n+1)(2n+1) - Σ(t³ - t)/2) / 24.
    let nf = n as f64;
    let mean = nf * (nf + 1.0) / 4.0;
    let sd = ((nf * (nf + 1.0) * (2.0 * nf + 1.0) - tie_term / 2.0) / 24.0).sqrt();
    let z = (statistic - mean) / sd;
    let p_approx = f64::min(1.0, 2.0 * normal_cdf(z));

    let ties = tie_term > 0.0;
    let zeros = n < d.len();
    let p_exact = (n <= EXACT_MAX_N && !ties && !zeros)
        // Without ties the statistic is a whole number.
        .then(|| f64::min(1.0, 2.0 * exact_cdf(n, statistic as usize)));

    Ok(Wilcoxon {
        n,
        w_plus,
        w_minus,
        statistic,
        z,
        p_exact,
        p_approx,
        effect_size_r: z.abs() / nf.sqrt(),
    })
}

/// Ranks 1..=n of `values`, ties sharing their average rank, and Σ(t³ - t) over tie groups.
fn average_ranks(values: &[f64]) -> (Vec<f64>, f64) {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut tie_term = 0.0;
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        // Positions start..end hold ranks start+1..=end; their average is (start+1+end)/2.
        let rank = (start + 1 + end) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = rank;
        }
        let t = (end - start) as f64;
        tie_term += t * t * t - t;
        start = end;
    }
    (ranks, tie_term)
}

/// P(W+ <= k) under the null for ranks 1..=n without ties: every subset of ranks is equally
/// likely to be the positive ones.
fn exact_cdf(n: usize, k: usize) -> f64 {
    assert!(n <= EXACT_MAX_N, "counts up to 2^{n} would not be exact");
    let max = n * (n + 1) / 2;
    // counts[w] = number of subsets of 1..=m with rank sum w, grown one rank m at a time.
    let mut counts = vec![0u64; max + 1];
    counts[0] = 1;
    for m in 1..=n {
        let top = m * (m + 1) / 2;
        for w in (m..=top).rev() {
            counts[w] += counts[w - m];
        }
    }
    // Below 2^53 both sums are exact in f64, and so is the division by 2^n.
    let below: u64 = counts[..=k.min(max)].iter().sum();
    below as f64 / (n as f64).exp2()
}

/// Φ(z), the standard normal CDF, with small relative error far into the lower tail.
pub(crate) fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z * FRAC_1_SQRT_2)
}

/// A p value for people: four decimals, or four significant digits in scientific notation
/// below 0.001.
pub fn format_p(p: f64) -> String {
    if p == 0.0 || p >= 1e-3 {
        format!("{p:.4}")
    } else {
        format!("{p:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_p_values_switch_to_scientific_notation() {
        assert_eq!(format_p(0.125), "0.1250");
        assert_eq!(format_p(2.73e-67), "2.730e-67");
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    // d = [2, -0.5, 3, 1, 4]: |d| ranks 3, 1, 4, 2, 5, so W+ = 3 + 4 + 2 + 5 = 14 and W- = 1.
    // Mean 5·6/4 = 7.5, variance 5·6·11/24 = 13.75, Z = (1 - 7.5)/√13.75 = -1.752919642404429.
    // Exactly, W+ <= 1 for the subsets {} and {1} of 32, so p = 2·2/32 = 0.125.
    // SciPy: p_approx = 0.07961580146011343.
    const HAND: [f64; 5] = [2.0, -0.5, 3.0, 1.0, 4.0];

    #[test]
    fn a_five_pair_case_matches_the_hand_computation() {
        let w = wilcoxon_diffs(&HAND).unwrap();
        assert_eq!((w.n, w.w_plus, w.w_minus, w.statistic), (5, 14.0, 1.0, 1.0));
        assert!(close(w.z, -1.752_919_642_404_429_3, 1e-14), "{}", w.z);
        assert!(close(w.p_approx, 0.079_615_801_460_113_43, 1e-12));
        assert_eq!(w.p_exact, Some(0.125));
        assert!(close(w.effect_size_r, 0.783_929_495_902_185_3, 1e-14));
    }

    #[test]
    fn paired_samples_are_tested_on_their_differences() {
        let x = [10.0, 12.0, 9.0, 14.0, 11.0];
        let y = [8.0, 12.5, 6.0, 13.0, 7.0];
        assert_eq!(wilcoxon(&x, &y), wilcoxon_diffs(&HAND));
    }

    #[test]
    fn zero_differences_are_dropped_and_rule_out_the_exact_p() {
        let with_zeros = [0.0, 2.0, -0.5, 0.0, 3.0, 1.0, -0.0, 4.0];
        let w = wilcoxon_diffs(&with_zeros).unwrap();
        let hand = wilcoxon_diffs(&HAND).unwrap();
        assert_eq!((w.n, w.statistic, w.z), (hand.n, hand.statistic, hand.z));
        assert_eq!(w.p_exact, None);
    }

    // d = [1, -1, 2, 2, 2, 3]: ranks 1.5, 1.5, 4, 4, 4, 6, so W+ = 19.5 and W- = 1.5. Tie groups
    // of 2 and 3 give Σ(t³ - t) = 6 + 24 = 30; variance (6·7·13 - 30/2)/24 = 22.125, and
    // Z = (1.5 - 10.5)/√22.125 = -1.913378412429842 (SciPy: p = 0.05569962596664958).
    #[test]
    fn ties_get_average_ranks_and_shrink_the_variance() {
        let w = wilcoxon_diffs(&[1.0, -1.0, 2.0, 2.0, 2.0, 3.0]).unwrap();
        assert_eq!((w.n, w.w_plus, w.w_minus, w.statistic), (6, 19.5, 1.5, 1.5));
        assert!(close(w.z, -1.913_378_412_429_842, 1e-14), "{}", w.z);
        assert!(close(w.p_approx, 0.055_699_625_966_649_58, 1e-12));
        assert_eq!(w.p_exact, None);
    }

    #[test]
    fn the_exact_p_stops_after_fifty_pairs() {
        let d: Vec<f64> = (1..=51)
            .map(|i| if i % 3 == 0 { -i } else { i } as f64)
            .collect();
        assert!(wilcoxon_diffs(&d[..50]).unwrap().p_exact.is_some());
        assert_eq!(wilcoxon_diffs(&d).unwrap().p_exact, None);
    }

    #[test]
    fn the_exact_distribution_sums_to_one_and_is_symmetric() {
        assert_eq!(exact_cdf(10, 55), 1.0);
        // P(W <= 27) + P(W <= 27) = 1 for n = 10 (mean 27.5): the distribution is symmetric.
        assert_eq!(exact_cdf(10, 27), 0.5);
        assert_eq!(exact_cdf(50, 0), 0.5f64.powi(50));
    }

    #[test]
    fn one_sided_samples_have_the_smallest_exact_p() {
        let d: Vec<f64> = (1..=12).map(|i| -f64::from(i)).collect();
        let w = wilcoxon_diffs(&d).unwrap();
        assert_eq!((w.w_plus, w.w_minus, w.statistic), (0.0, 78.0, 0.0));
        assert_eq!(w.p_exact, Some(2.0 / 4096.0));
    }

    #[test]
    fn the_normal_cdf_is_accurate_in_the_tail() {
        // scipy.special.ndtr
        let cases = [
            (0.0, 0.5),
            (-0.1, 0.460_172_162_722_971),
            (0.3, 0.617_911_422_188_952_6),
            (-1.0, 0.158_655_253_931_457_07),
            (-3.0, 0.001_349_898_031_630_093_3),
            (2.5, 0.993_790_334_674_223_8),
            (-8.0, 6.220_960_574_271_74e-16),
            (-15.0, 3.670_966_199_312_698_6e-51),
            (-30.0, 4.906_713_927_147_908e-198),
            (-37.0, 5.725_571_222_523_926_6e-300),
        ];
        for (z, p) in cases {
            assert!(close(normal_cdf(z), p, 1e-13), "Φ({z}) = {}", normal_cdf(z));
        }
        // Φ(-10) to 17 digits from the literature: 7.6198530241605260659e-24.
        assert!(close(normal_cdf(-10.0), 7.619_853_024_160_526e-24, 1e-13));
    }

    #[test]
    fn unpaired_samples_are_an_error() {
        let err = wilcoxon(&[1.0, 2.0], &[1.0]).unwrap_err();
        assert_eq!(err, WilcoxonError::LengthMismatch { x: 2, y: 1 });
    }

    #[test]
    fn a_non_finite_value_names_its_row() {
        let err = wilcoxon(&[1.0, 2.0, 3.0], &[0.0, f64::NAN, 1.0]).unwrap_err();
        assert!(matches!(
            err,
            WilcoxonError::NonFinite {
                row: 2,
                column: "y",
                ..
            }
        ));
        assert!(err.to_string().starts_with("row 2: y = NaN"), "{err}");
        let err = wilcoxon(&[f64::MAX], &[-f64::MAX]).unwrap_err();
        assert!(err.to_string().contains("x - y = inf"), "{err}");
    }

    #[test]
    fn all_zero_differences_are_an_error() {
        let err = wilcoxon(&[1.0, 2.0], &[1.0, 2.0]).unwrap_err();
        assert_eq!(err, WilcoxonError::NoNonZeroDifferences { pairs: 2 });
        assert!(err.to_string().contains("at least 1 pair with x != y"));
        assert!(wilcoxon_diffs(&[]).is_err());
    }
}
