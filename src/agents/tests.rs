//! Tests of the agents' mechanics, on small networks where the point is not learning.

use crate::rng::SeededRng;
use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::*;
use rand::SeedableRng;

use super::agent::{Representation, window_batch};
use super::nets::values;
use super::*;
use crate::agents::fill_memory;
use crate::envs::{EnvConfig, EnvKind, HORIZON};

/// Small networks and no random start, for the agents' unit tests.
pub(super) fn small() -> AgentConfig {
    AgentConfig::new()
        .with_sac_hidden(32)
        .with_rep_hidden(16)
        .with_batch_windows(8)
        .with_random_interactions(0)
}

fn agent(method: Method, env: EnvKind, config: AgentConfig) -> Agent {
    let spec = env.build(EnvConfig::default()).spec().clone();
    Agent::new(method, &spec, config)
}

fn filled(method: Method, n: usize) -> (Agent, SeededRng) {
    filled_with(method, small(), n)
}

fn filled_with(method: Method, config: AgentConfig, n: usize) -> (Agent, SeededRng) {
    let mut a = agent(method, EnvKind::Circle, config);
    let mut rng = SeededRng::seed_from_u64(7);
    fill_memory(&mut a, EnvKind::Circle, n, &mut rng);
    (a, rng)
}

/// Every float parameter of a module, flattened in visiting order.
fn params<M: Module>(m: &M) -> Vec<Vec<f32>> {
    struct Grab(Vec<Vec<f32>>);
    impl ModuleVisitor for Grab {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0.push(values(p.val().inner()));
        }
    }
    let mut g = Grab(Vec::new());
    m.visit(&mut g);
    g.0
}

fn rili_params(a: &Agent) -> Vec<Vec<f32>> {
    match &a.rep {
        Representation::Rili(r) => params(&r.nets),
        _ => panic!("not a RILI agent"),
    }
}

#[test]
fn the_rili_loss_decreases_on_a_fixed_batch() {
    let (mut a, mut rng) = filled(Method::Rili, 60);
    let windows = a.memory.sample(16, &mut rng);
    let batch = window_batch(&windows, 1.0);
    let device = a.device.clone();
    let Representation::Rili(r) = &mut a.rep else {
        unreachable!()
    };
    let losses: Vec<f32> = (0..60)
        .map(|_| r.update(&batch, &mut SeededRng::seed_from_u64(1), &device))
        .collect();
    let (first, last) = (losses[0], losses[59]);
    assert!(last < 0.5 * first, "loss went from {first} to {last}");
}

#[test]
fn sac_updates_never_change_the_representation() {
    let (mut a, mut rng) = filled(Method::Rili, 60);
    a.update(&mut rng).expect("ready");
    let before = rili_params(&a);
    let windows = a.memory.sample(8, &mut rng);
    let latents = vec![0.5; 2 * windows.len() * a.latent_dim()];
    let batch = a.transitions(&windows, &latents);
    let actor_before = params(&a.sac.actor);
    a.sac.update(&batch, &mut rng);
    assert_eq!(
        rili_params(&a),
        before,
        "a SAC step moved the representation"
    );
    assert_ne!(
        params(&a.sac.actor),
        actor_before,
        "the SAC step did nothing"
    );
}

#[test]
fn target_critics_move_by_exactly_tau() {
    let (mut a, mut rng) = filled(Method::Sac, 60);
    a.update(&mut rng).expect("ready");
    let target_before = params(&a.sac.target);
    a.update(&mut rng).expect("ready");
    let online = params(&a.sac.critics);
    let target = params(&a.sac.target);
    let tau = a.config.tau as f32;
    for ((t0, o), t1) in target_before.iter().zip(&online).zip(&target) {
        for ((t0, o), t1) in t0.iter().zip(o).zip(t1) {
            let want = (1.0 - tau) * t0 + tau * o;
            assert!(
                (t1 - want).abs() <= 1e-6 * (1.0 + want.abs()),
                "{t1} vs {want}"
            );
        }
    }
    assert_ne!(target, target_before);
}

#[test]
fn a_checkpoint_round_trip_reproduces_the_next_actions() {
    for method in Method::ALL {
        let (mut a, mut rng) = filled(method, 60);
        for _ in 0..3 {
            a.update(&mut rng);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("agent.ckpt");
        a.save(&path).unwrap();
        let spec = EnvKind::Circle.build(EnvConfig::default()).spec().clone();
        let mut b = Agent::load(&path, method, &spec).unwrap();
        b.set_memory(a.memory.clone());
        assert_eq!(b.updates(), a.updates());
        let history: Vec<Interaction> = a.memory.iter().map(|(_, i)| i.clone()).take(6).collect();
        let act = |x: &mut Agent, seed: u64| {
            let mut r = SeededRng::seed_from_u64(seed);
            // One more update on each side first: the optimiser states must match too.
            x.update(&mut r);
            let latent = x.latent(&history, &mut r);
            (0..10)
                .flat_map(|_| x.act(0, &[0.0, 0.5], &latent, &[0.1, 0.2], Mode::Sample, &mut r))
                .collect::<Vec<f32>>()
        };
        assert_eq!(act(&mut a, 9), act(&mut b, 9), "{method}");
    }
}

#[test]
fn a_checkpoint_of_another_method_or_environment_is_refused() {
    let a = agent(Method::Lili, EnvKind::Circle, small());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agent.ckpt");
    a.save(&path).unwrap();
    let circle = EnvKind::Circle.build(EnvConfig::default()).spec().clone();
    let robot = EnvKind::Robot.build(EnvConfig::default()).spec().clone();
    let err = Agent::load(&path, Method::Rili, &circle)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("lili agent for circle, not a rili agent"),
        "{err}"
    );
    let err = Agent::load(&path, Method::Lili, &robot)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("not a lili agent for robot"), "{err}");
    std::fs::write(&path, b"garbage").unwrap();
    let err = Agent::load(&path, Method::Lili, &circle)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("not a rili checkpoint"), "{err}");
}

#[test]
fn the_rili_latent_is_zeros_until_four_interactions_exist() {
    let (a, mut rng) = filled(Method::Rili, 6);
    let history: Vec<Interaction> = a.memory.iter().map(|(_, i)| i.clone()).collect();
    for k in 0..4 {
        assert_eq!(
            a.latent(&history[..k], &mut rng),
            vec![0.0; 30],
            "{k} interactions"
        );
    }
    let latent = a.latent(&history[..4], &mut rng);
    assert_eq!(latent.len(), 30);
    assert!(latent.iter().any(|x| *x != 0.0));
}

#[test]
fn lili_sees_ten_numbers_and_rili_thirty() {
    assert_eq!(
        agent(Method::Lili, EnvKind::Circle, small()).latent_dim(),
        10
    );
    assert_eq!(
        agent(Method::Sili, EnvKind::Circle, small()).latent_dim(),
        10
    );
    assert_eq!(
        agent(Method::Rili, EnvKind::Circle, small()).latent_dim(),
        30
    );
    assert_eq!(agent(Method::Sac, EnvKind::Circle, small()).latent_dim(), 0);
}

#[test]
fn updates_start_once_more_than_fifty_interactions_are_stored() {
    let (mut a, mut rng) = filled(Method::Lili, 50);
    assert!(a.update(&mut rng).is_none());
    fill_memory(&mut a, EnvKind::Circle, 1, &mut rng);
    assert!(a.update(&mut rng).is_some());
    assert_eq!(a.updates(), 1);
}

#[test]
fn actions_stay_in_the_box_and_explore_at_first() {
    let spec = EnvKind::Robot.build(EnvConfig::default()).spec().clone();
    let a = Agent::new(Method::Sac, &spec, AgentConfig::new().with_sac_hidden(16));
    let mut rng = SeededRng::seed_from_u64(3);
    assert!(a.exploring());
    for mode in [Mode::Explore, Mode::Sample, Mode::Greedy] {
        let act = a.act(0, &spec.home, &[], &[], mode, &mut rng);
        assert_eq!(act.len(), 3);
        assert!(act.iter().all(|x| x.abs() <= spec.action_bound), "{act:?}");
    }
}

#[test]
fn a_plan_holds_every_state_and_action_of_the_interaction() {
    let (a, mut rng) = filled(Method::Rili, 5);
    let history: Vec<Interaction> = a.memory.iter().map(|(_, i)| i.clone()).collect();
    let plan = a.plan(
        &history,
        |s, u| vec![s[0] + u[0], s[1] + u[1]],
        Mode::Sample,
        &mut rng,
    );
    assert_eq!(plan.states.len(), (HORIZON + 1) * 2);
    assert_eq!(plan.actions.len(), HORIZON * 2);
    assert_eq!(&plan.states[..2], &[0.0, 0.5]);
    let end = plan
        .actions
        .chunks(2)
        .fold([0.0, 0.5], |p, u| [p[0] + u[0], p[1] + u[1]]);
    assert!((end[0] - plan.states[20]).abs() < 1e-6 && (end[1] - plan.states[21]).abs() < 1e-6);
}

#[test]
fn planning_on_plain_arrays_gives_the_actions_of_the_tensor_actor() {
    for (method, time) in [
        (Method::Rili, false),
        (Method::Lili, false),
        (Method::Sac, false),
        (Method::Rili, true),
    ] {
        let (mut a, mut rng) = filled_with(method, small().with_time_input(time), 60);
        for _ in 0..3 {
            a.update(&mut rng);
        }
        let history: Vec<Interaction> = a.memory.iter().map(|(_, i)| i.clone()).collect();
        let step = |s: &[f32], u: &[f32]| vec![s[0] + u[0], s[1] + u[1]];
        for mode in [Mode::Sample, Mode::Greedy] {
            let plan = a.plan(&history, step, mode, &mut SeededRng::seed_from_u64(11));
            // The same interaction one tensor action at a time, from the same draws.
            let mut rng = SeededRng::seed_from_u64(11);
            let latent = a.latent(&history, &mut rng);
            assert_eq!(plan.latent, latent);
            let mut state = a.spec.home.clone();
            for (t, planned) in plan.actions.chunks(2).enumerate() {
                let act = a.act(t, &state, &latent, &[], mode, &mut rng);
                for (p, q) in planned.iter().zip(&act) {
                    assert!(
                        (p - q).abs() < 1e-5,
                        "{method:?} {mode:?} step {t}: {p} vs {q}"
                    );
                }
                state = step(&state, planned);
            }
        }
    }
}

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
    for method in [Method::Rili, Method::Lili, Method::Sac] {
        let (mut one, rng) = filled(method, 60);
        let mut two = filled(method, 60).0;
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
