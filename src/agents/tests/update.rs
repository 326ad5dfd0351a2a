//! Tests of the update's arithmetic: the shared actor pass, two threads, subnormals, the
//! products computed.

use super::*;

#[test]
fn the_shared_actor_pass_computes_the_plain_sac_update() {
    // Two identical agents and batches: one takes the production update, the other the plain
    // one with a second actor pass over every next observation. Same losses, same weights.
    for method in [Method::Rili, Method::Sac, Method::Oracle] {
        let (a, mut rng) = filled(method, 60);
        let (mut fast, mut plain) = (a, filled(method, 60).0);
        let windows = fast.memory.sample(8, &mut rng);
        let latents = vec![0.25; 2 * windows.len() * fast.latent_dim()];
        let batch = fast.transitions(&windows, &latents);
        let (mut r1, mut r2) = (SeededRng::seed_from_u64(3), SeededRng::seed_from_u64(3));
        for _ in 0..3 {
            let l1 = fast.sac.update(&batch, &mut r1);
            let l2 = plain.sac.update_plain(&batch, &mut r2);
            assert_eq!(l1, l2, "{method:?}");
        }
        for (m1, m2) in [
            (params(&fast.sac.actor), params(&plain.sac.actor)),
            (params(&fast.sac.critics), params(&plain.sac.critics)),
            (params(&fast.sac.target), params(&plain.sac.target)),
        ] {
            for (x, y) in m1.iter().flatten().zip(m2.iter().flatten()) {
                assert_eq!(x.to_bits(), y.to_bits(), "{method:?}: {x} vs {y}");
            }
        }
    }
}

#[test]
fn two_threads_give_the_one_thread_update_to_rounding() {
    // The two halves' losses and gradients are summed: the same update, to float rounding.
    let close = |x: f32, y: f32, what: &str| {
        assert!(
            (x - y).abs() <= 1e-4 * x.abs().max(y.abs()).max(1.0),
            "{what}: {x} vs {y}"
        );
    };
    let configs = [small(), small().with_reward_centering(0.05)];
    for (method, config) in [Method::Rili, Method::Lili, Method::Sac]
        .into_iter()
        .flat_map(|m| configs.iter().map(move |c| (m, c.clone())))
    {
        let (mut one, rng) = filled_with(method, config.clone(), 60);
        let mut two = filled_with(method, config, 60).0;
        two.set_two_threads(true);
        assert!(two.two_threads() && !one.two_threads());
        let (mut r1, mut r2) = (rng.clone(), rng);
        for _ in 0..3 {
            let l1 = one.update(&mut r1).expect("ready");
            let l2 = two.update(&mut r2).expect("ready");
            close(l1.sac.critic, l2.sac.critic, "critic loss");
            close(l1.sac.actor, l2.sac.actor, "actor loss");
            assert_eq!(l1.representation.is_some(), l2.representation.is_some());
            if let (Some(a), Some(b)) = (l1.representation, l2.representation) {
                close(a, b, "representation loss");
            }
        }
        for (m1, m2) in [
            (params(&one.sac.actor), params(&two.sac.actor)),
            (params(&one.sac.critics), params(&two.sac.critics)),
            (params(&one.sac.target), params(&two.sac.target)),
        ] {
            for (x, y) in m1.iter().flatten().zip(m2.iter().flatten()) {
                assert!((x - y).abs() <= 1e-5, "{method:?}: {x} vs {y}");
            }
        }
        let (c1, c2) = (one.sac.reward_center(), two.sac.reward_center());
        close(c1, c2, "average reward");
        assert_eq!(c1 != 0.0, one.config.reward_centering != 0.0);
        if method == Method::Rili {
            // The representation step stays on one thread and draws the same noise.
            assert_eq!(rili_params(&one), rili_params(&two));
        }
    }
}

#[test]
fn an_update_flushes_subnormals_on_its_thread_and_the_threads_it_starts() {
    // Subnormal floats slowed long runs by about a quarter; an update turns them off.
    let tiny = || std::hint::black_box(f32::MIN_POSITIVE) / std::hint::black_box(4.0f32);
    std::thread::spawn(move || {
        assert!(tiny() > 0.0, "a new test thread keeps subnormals");
        let (mut a, mut rng) = filled(Method::Sac, 60);
        a.set_two_threads(true);
        a.update(&mut rng).expect("ready");
        if cfg!(target_arch = "x86_64") {
            assert_eq!(tiny(), 0.0, "the update's thread flushes them");
            let helper = std::thread::spawn(tiny).join().expect("a helper thread");
            assert_eq!(helper, 0.0, "a thread it starts does too");
            let halves = super::split::on_two_threads(|_| tiny());
            assert_eq!(halves, [0.0, 0.0], "and the two-thread updates' helper");
        }
    })
    .join()
    .expect("the test's thread");
}

#[cfg(not(feature = "flex"))]
#[test]
fn a_sac_update_computes_the_products_it_needs_and_no_more() {
    // Counted m·k·n for each [m, k]·[k, n]. The actor's step goes back through the critics
    // without their weight gradients; no layer's input gradient is computed where the input is
    // data; only the next observations that are no following row's go through the actor again.
    // The two-thread update computes the same products in halves, its helper's counted here.
    for two in [false, true] {
        let (mut a, mut rng) = filled(Method::Sac, 60);
        a.set_two_threads(two);
        let windows = a.memory.sample(8, &mut rng);
        let batch = a.transitions(&windows, &[]);
        let (od, ad, h) = (a.sac.obs_dim(), a.spec.action_dim, a.config.sac_hidden);
        let n = batch.rewards.len();
        let extra = (0..n)
            .filter(|&i| {
                i + 1 == n
                    || batch.next_obs[i * od..(i + 1) * od] != batch.obs[(i + 1) * od..][..od]
            })
            .count();
        assert!(0 < extra && extra < n, "{extra} of {n}");
        // One row through each network's layers, and through the layers past the first.
        let actor = od * h + h * h + h * 2 * ad;
        let actor_inner = h * h + h * 2 * ad;
        let critic = (od + ad) * h + h * h + h;
        let critic_inner = h * h + h;
        let expected = n * actor        // the actor's heads, with a graph
            + extra * actor             // the other next observations, without
            + 2 * n * critic            // the target critics
            + 2 * n * critic            // the critics' forward pass
            + 2 * n * critic            // their weight gradients
            + 2 * n * critic_inner      // their inner layers' input gradients
            + 2 * n * critic            // the actor's loss through the updated critics
            + 2 * n * critic            // back to the action, every layer's input gradient
            + n * actor                 // the actor's weight gradients
            + n * actor_inner; // its inner layers' input gradients
        let before = super::nets::multiply_adds();
        a.sac.update(&batch, &mut rng);
        assert_eq!(
            super::nets::multiply_adds() - before,
            expected as u64,
            "two threads: {two}"
        );
    }
}

#[test]
fn reward_centering_learns_the_average_reward_and_the_critics_values_around_it() {
    // Random actions in Circle cost about 100 a step. Centred, the estimate comes to the
    // average reward of the data within a few hundred updates, while the critics, whose
    // uncentred targets would drift towards r̄ / (1 − γ), stay near zero.
    let (mut plain, mut r1) = filled(Method::Sac, 60);
    let (mut centred, mut r2) = filled_with(Method::Sac, small().with_reward_centering(0.05), 60);
    let rewards: Vec<f32> = centred
        .memory
        .iter()
        .flat_map(|(_, i)| i.rewards.clone())
        .collect();
    let average = rewards.iter().sum::<f32>() / rewards.len() as f32;
    assert!(average < -50.0, "random actions cost {average} a step");
    assert_eq!(centred.sac.reward_center(), 0.0);
    for _ in 0..300 {
        plain.update(&mut r1).expect("ready");
        centred.update(&mut r2).expect("ready");
    }
    assert_eq!(plain.sac.reward_center(), 0.0, "off, nothing is learned");
    let center = centred.sac.reward_center();
    assert!(
        (center - average).abs() < 0.05 * average.abs(),
        "the estimate {center} against the data's average {average}"
    );
    let windows = plain.memory.sample(8, &mut r1);
    let batch = plain.transitions(&windows, &[]);
    let n = batch.rewards.len();
    let mean_q = |a: &Agent| {
        let (od, ad) = (a.sac.obs_dim(), a.spec.action_dim);
        let obs = super::nets::matrix(batch.obs.clone(), n, od, &a.device);
        let actions = super::nets::matrix(batch.actions.clone(), n, ad, &a.device);
        let (q, _) = a.sac.critics.forward(obs, actions);
        q.inner().mean().into_scalar::<f32>()
    };
    let (q_plain, q_centred) = (mean_q(&plain), mean_q(&centred));
    assert!(
        q_centred.abs() < 0.25 * q_plain.abs(),
        "mean Q centred {q_centred}, uncentred {q_plain}"
    );
}

#[test]
fn a_centred_reward_of_k_steps_loses_the_average_reward_of_each() {
    // An n-step reward sums k discounted steps, so it loses Σ_{j<k} γ^j times the average.
    let (mut a, _) = filled_with(Method::Sac, small().with_reward_centering(0.01), 1);
    a.sac.reward_center = -50.0;
    let g = a.config.gamma as f32;
    let mut batch = super::sac::Transitions {
        rewards: vec![-10.0, -20.0, -30.0],
        ..Default::default()
    };
    let got = |a: &Agent, b: &super::sac::Transitions| values(a.sac.rewards(b));
    assert_eq!(got(&a, &batch), [40.0, 30.0, 20.0], "one step each");
    batch.discounts = vec![g, g * g, g * g * g];
    let want = [
        -10.0 + 50.0,
        -20.0 + 50.0 * (1.0 + g),
        -30.0 + 50.0 * (1.0 + g + g * g),
    ];
    for (x, y) in got(&a, &batch).iter().zip(want) {
        assert!((x - y).abs() < 1e-3, "{x} against {y}");
    }
    let (plain, _) = filled(Method::Sac, 1);
    assert_eq!(
        got(&plain, &batch),
        [-10.0, -20.0, -30.0],
        "off: the raw rewards"
    );
}
