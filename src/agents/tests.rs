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

mod batches;
mod update;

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
fn rili_with_latent_means_gives_one_latent_per_history_and_draws_nothing() {
    use rand::RngCore;
    for means in [false, true] {
        let (mut a, mut rng) = filled_with(Method::Rili, small().with_latent_means(means), 60);
        for _ in 0..3 {
            a.update(&mut rng);
        }
        let history: Vec<Interaction> = a.memory.iter().map(|(_, i)| i.clone()).collect();
        let (mut r1, mut r2) = (SeededRng::seed_from_u64(1), SeededRng::seed_from_u64(2));
        let (l1, l2) = (a.latent(&history, &mut r1), a.latent(&history, &mut r2));
        assert_eq!(l1.len(), 30);
        let fresh = SeededRng::seed_from_u64(1).next_u64();
        if means {
            assert_eq!(l1, l2);
            assert_eq!(r1.next_u64(), fresh, "the latent drew from the generator");
        } else {
            // ẑ, its σ (φ reads the sampled p) and p all come from the draws.
            for part in [0..10, 10..20, 20..30] {
                assert_ne!(l1[part.clone()], l2[part]);
            }
            assert_ne!(r1.next_u64(), fresh);
        }
    }
}

#[test]
fn the_slow_copy_of_the_representation_follows_it_by_rep_tau() {
    // One update from the same memory and generator: the representation learns the same with
    // any `rep_tau` (the copy draws nothing), and the policy reads the copy. With 1 the copy is
    // the networks; with 0.05 it lies 5% of the way from the initial networks to them.
    for method in [Method::Rili, Method::Lili] {
        let at = |tau: f64| {
            let (mut a, mut rng) = filled_with(method, small().with_rep_tau(tau), 60);
            let before = a.planner();
            a.update(&mut rng).expect("ready");
            (a, before)
        };
        let (plain, _) = at(0.0);
        let (whole, _) = at(1.0);
        let (slow, before) = at(0.05);
        let nets = |a: &Agent| match &a.rep {
            Representation::Rili(r) => params(&r.nets),
            Representation::Lili(l) => params(&l.nets),
            Representation::None => unreachable!(),
        };
        let read = |a: &Agent| match &a.rep {
            Representation::Rili(r) => params(&r.slow.reader(&r.nets)),
            Representation::Lili(l) => params(&l.slow.reader(&l.nets)),
            Representation::None => unreachable!(),
        };
        assert_eq!(nets(&plain), nets(&whole), "{method}");
        assert_eq!(nets(&plain), nets(&slow), "{method}");
        assert_eq!(read(&plain), nets(&plain), "{method}");
        assert_eq!(read(&whole), nets(&whole), "{method}");
        let start = match &before.rep {
            super::planner::PlannerRep::Rili(n) => params(n),
            super::planner::PlannerRep::Lili(n) => params(n),
            super::planner::PlannerRep::None => unreachable!(),
        };
        let (now, copy) = (nets(&slow), read(&slow));
        let mut moved = 0;
        for ((x0, x1), c) in start
            .iter()
            .flatten()
            .zip(now.iter().flatten())
            .zip(copy.iter().flatten())
        {
            let expected = 0.95 * x0 + 0.05 * x1;
            assert!((c - expected).abs() <= 1e-6, "{method}: {c} vs {expected}");
            moved += usize::from(x0 != x1);
        }
        assert!(moved > 0, "{method}: the update moved no weight");
        // The latent the policy reads comes from the copy, not from the networks.
        let history: Vec<Interaction> = slow.memory.iter().map(|(_, i)| i.clone()).collect();
        let latent = |a: &Agent| a.latent(&history, &mut SeededRng::seed_from_u64(5));
        assert_eq!(latent(&plain), latent(&whole), "{method}");
        assert_ne!(latent(&plain), latent(&slow), "{method}");
    }
}

#[test]
fn more_representation_steps_take_fresh_windows_and_report_the_first_loss() {
    for method in [Method::Rili, Method::Lili] {
        let (mut one, mut r1) = filled_with(method, small(), 60);
        let (mut two, mut r2) = filled_with(method, small().with_rep_updates(2), 60);
        let (l1, l2) = (one.update(&mut r1).unwrap(), two.update(&mut r2).unwrap());
        // The first step is the same one; the second moves the networks further.
        assert_eq!(l1.representation, l2.representation, "{method}");
        let nets = |a: &Agent| match &a.rep {
            Representation::Rili(r) => params(&r.nets),
            Representation::Lili(l) => params(&l.nets),
            Representation::None => unreachable!(),
        };
        assert_ne!(nets(&one), nets(&two), "{method}");
        // SAC learns on the same windows, with the latents of the further representation.
        assert_ne!(l1.sac, l2.sac, "{method}");
    }
}
