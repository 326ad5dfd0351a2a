//! Tests of SAC's batches: the time input, n-step targets, SILI's reward.

use super::*;

#[test]
fn time_input_gives_policy_and_critics_the_steps_share_of_the_interaction() {
    for method in [Method::Rili, Method::Oracle] {
        let (plain, _) = filled(method, 60);
        let (a, mut rng) = filled_with(method, small().with_time_input(true), 60);
        let windows = a.memory.sample(3, &mut rng);
        let latents = vec![0.5; 2 * windows.len() * a.latent_dim()];
        let (with, without) = (
            a.transitions(&windows, &latents),
            plain.transitions(&windows, &latents),
        );
        let dim = without.obs.len() / without.rewards.len();
        assert_eq!(with.obs.len(), with.rewards.len() * (dim + 1), "{method:?}");
        for (n, (row, next)) in with
            .obs
            .chunks(dim + 1)
            .zip(with.next_obs.chunks(dim + 1))
            .enumerate()
        {
            let step = n % HORIZON;
            // The state (2 numbers), the share t / H, then what the paper's agent reads.
            let (plain_row, plain_next) = (
                &without.obs[n * dim..(n + 1) * dim],
                &without.next_obs[n * dim..(n + 1) * dim],
            );
            assert_eq!(row[2], step as f32 / HORIZON as f32, "{method:?} row {n}");
            let next_share = if step + 1 == HORIZON {
                0.0
            } else {
                (step + 1) as f32 / HORIZON as f32
            };
            assert_eq!(next[2], next_share, "{method:?} row {n}: home starts at 0");
            assert_eq!([&row[..2], &row[3..]].concat(), plain_row);
            assert_eq!([&next[..2], &next[3..]].concat(), plain_next);
        }
        assert_eq!(with.rewards, without.rewards);
        // The policy reads it: the same state and latent at another step, another action.
        let latent = vec![0.5; a.latent_dim()];
        let oracle = [0.1, 0.2];
        let r = || SeededRng::seed_from_u64(1);
        let at = |step| a.act(step, &[0.0, 0.5], &latent, &oracle, Mode::Greedy, &mut r());
        assert_ne!(at(0), at(9), "{method:?}");
        let still = |step| plain.act(step, &[0.0, 0.5], &latent, &oracle, Mode::Greedy, &mut r());
        assert_eq!(still(0), still(9), "{method:?} without time_input");
    }
}

#[test]
fn n_step_targets_sum_rewards_to_the_interactions_end_at_most() {
    let (plain, _) = filled(Method::Oracle, 60);
    let (a, mut rng) = filled_with(Method::Oracle, small().with_n_step(4), 60);
    let windows = a.memory.sample(3, &mut rng);
    let (one, four) = (
        plain.transitions(&windows, &[]),
        a.transitions(&windows, &[]),
    );
    assert!(
        one.discounts.is_empty(),
        "one step: γ for every row, as the paper"
    );
    let od = one.obs.len() / one.rewards.len();
    let g = a.config.gamma;
    for row in 0..one.rewards.len() {
        let step = row % HORIZON;
        let k = 4.min(HORIZON - step);
        let want: f64 = (0..k)
            .map(|j| g.powi(j as i32) * f64::from(one.rewards[row + j]))
            .sum();
        assert!(
            (f64::from(four.rewards[row]) - want).abs() < 1e-3,
            "row {row}"
        );
        assert_eq!(four.discounts[row], g.powi(k as i32) as f32, "row {row}");
        let last = row + k - 1;
        assert_eq!(
            four.next_obs[row * od..(row + 1) * od],
            one.next_obs[last * od..(last + 1) * od],
            "row {row} bootstraps from step {}",
            step + k
        );
    }
    assert_eq!((four.obs, four.actions), (one.obs, one.actions));
    // The last steps stop at the interaction's end: step 9 keeps its one-step target.
    assert_eq!(four.rewards[HORIZON - 1], one.rewards[HORIZON - 1]);
    // A learning step runs on it.
    let mut a = a;
    assert!(a.update(&mut rng).is_some_and(|l| l.sac.critic.is_finite()));
}

#[test]
fn sili_rewards_the_partner_for_keeping_its_strategy() {
    let (a, mut rng) = filled(Method::Sili, 60);
    let windows = a.memory.sample(2, &mut rng);
    let l = a.latent_dim();
    // Window 0 predicts the same strategy twice, window 1 one that moved by 1 in one number.
    let mut latents = vec![0.0; 4 * l];
    latents[3 * l] = 1.0;
    let t = a.transitions(&windows, &latents);
    let last = |w: usize| t.rewards[w * HORIZON + HORIZON - 1];
    let raw = |w: usize| windows[w][1].rewards[HORIZON - 1];
    let beta = a.config.sili_beta as f32;
    assert!((last(0) - (1.0 - beta) * raw(0)).abs() < 1e-3);
    let want = (1.0 - beta) * raw(1) - beta * a.config.sili_scale as f32;
    assert!((last(1) - want).abs() < 1e-3, "{} vs {want}", last(1));
    assert_eq!(
        t.rewards[0], windows[0][1].rewards[0],
        "other steps keep their reward"
    );
}
