//! The PAC-Bayes bound of the paper (Equation "gen_bound"), for a frozen agent's cost.

/// The bound on the expected normalised cost over the whole population of partners, holding
/// with probability at least `1 − delta`: `C_S + sqrt((KL + ln(2·sqrt(N) / δ)) / (2N))`, for a
/// measured mean normalised cost `cost` in [0, 1] over `n` partners and the KL divergence `kl`
/// between the latent posterior and its prior.
pub fn pac_bayes_bound(cost: f64, kl: f64, n: f64, delta: f64) -> f64 {
    cost + ((kl + (2.0 * n.sqrt() / delta).ln()) / (2.0 * n)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bound_adds_the_complexity_term_to_the_measured_cost() {
        // N = 40, δ = 0.05, KL = 3: ln(2·√40/0.05) = ln(252.98) = 5.5333; (3 + 5.5333)/80.
        let b = pac_bayes_bound(0.2, 3.0, 40.0, 0.05);
        assert!((b - (0.2 + (8.533_3f64 / 80.0).sqrt())).abs() < 1e-4, "{b}");
        // More partners, a tighter bound; a larger KL, a looser one.
        assert!(pac_bayes_bound(0.2, 3.0, 400.0, 0.05) < b);
        assert!(pac_bayes_bound(0.2, 30.0, 40.0, 0.05) > b);
    }
}
