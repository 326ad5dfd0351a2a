//! Tag (study 1): Circle with simulated people who may move at most a limited arc at a time.

use std::f32::consts::{FRAC_PI_2, PI, TAU};

use crate::rng::SeededRng;
use rand::Rng;

use super::circle::{Chase, CircleDynamics, circle_spec, point, wrap};
use super::{EnvConfig, EnvSpec, Environment, Outcome, Step, chance, distance};

/// The paper's limit on one move of the person along the circle: a quarter turn.
pub const DEFAULT_MAX_STEP: f32 = FRAC_PI_2;
/// The robot catches the person when it ends closer than this.
pub const CATCH_DISTANCE: f32 = 0.5;
/// Names of the per-interaction measures.
pub const MEASURES: [&str; 3] = ["distance", "caught", "upper_half"];

/// `next` limited to at most `max` radians from `prev` along the shorter arc, in `[0, 2π)`.
///
/// A point exactly opposite `prev` is reached clockwise.
pub fn clamp_arc(prev: f32, next: f32, max: f32) -> f32 {
    // The signed shorter-arc difference, in [−π, π).
    let delta = wrap(next - prev + PI) - PI;
    if delta.abs() <= max {
        wrap(next)
    } else {
        wrap(prev + max.copysign(delta))
    }
}

/// The distance from the robot's final position to the person hiding at angle `theta`.
pub fn distance_to(final_pos: &[f32], theta: f32) -> f32 {
    distance(final_pos, &point(theta))
}

/// True when the robot ended close enough to catch the person.
pub fn caught(distance: f32) -> bool {
    distance < CATCH_DISTANCE
}

/// True when the person hides on the upper half of the circle (y > 0), the robot's side.
pub fn upper_half(theta: f32) -> bool {
    theta.sin() > 0.0
}

/// The tag game with a simulated person following one of the Circle dynamics.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Tag {
    #[serde(skip)]
    spec: EnvSpec,
    /// The robot and where the person hides.
    pub chase: Chase,
    /// The person's current dynamics.
    pub dynamics: CircleDynamics,
    /// The largest move of the person between two interactions, in radians.
    pub max_step: f32,
}

impl Tag {
    /// A Tag environment with the paper's arc limit; call [`Environment::reset`] first.
    pub fn new(config: EnvConfig) -> Self {
        Self {
            spec: EnvSpec {
                measures: &MEASURES,
                ..circle_spec("tag")
            },
            chase: Chase::new(config),
            dynamics: CircleDynamics::One,
            max_step: DEFAULT_MAX_STEP,
        }
    }
}

impl Environment for Tag {
    serde_state!();
    chase_env!();

    fn reset(&mut self, rng: &mut SeededRng) {
        self.dynamics = CircleDynamics::random(rng);
        // The first hiding place is free of the arc limit.
        self.chase.restart(rng);
    }

    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome {
        let d = self.chase.final_distance();
        let c = &mut self.chase;
        let outcome = Outcome {
            partner: self.dynamics.id(),
            measures: vec![
                d as f64,
                f64::from(u8::from(caught(d))),
                f64::from(u8::from(upper_half(c.theta))),
            ],
        };
        if chance(rng, c.config.p_switch) {
            self.dynamics = CircleDynamics::random(rng);
        }
        let prev = c.theta;
        let mut wanted = c.theta;
        if chance(rng, c.config.p_reset) {
            wanted = rng.random_range(0.0..TAU);
        }
        wanted = self.dynamics.next_theta(wanted, &c.ego.state);
        // A person cannot jump: even a random reset is limited by the arc.
        c.theta = clamp_arc(prev, wanted, self.max_step);
        c.ego.go_home();
        outcome
    }

    fn partner(&self) -> u64 {
        self.dynamics.id()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::testing::{EPS, play_constant, rng, same_angle, steady};

    fn env_with(dynamics: CircleDynamics, theta: f32) -> (Tag, SeededRng) {
        let mut env = Tag::new(steady());
        let mut r = rng(3);
        env.reset(&mut r);
        env.dynamics = dynamics;
        env.chase.theta = theta;
        (env, r)
    }

    fn after_one_interaction(env: &mut Tag, r: &mut SeededRng, action: [f32; 2]) -> f32 {
        play_constant(env, &action);
        env.end_interaction(r);
        env.chase.theta
    }

    #[test]
    fn the_circle_dynamics_apply_within_the_arc() {
        // Every Circle rule moves at most a quarter turn, so the limit never bites.
        let out = [0.2, 0.2];
        let inside = [0.0, 0.0];
        let rows = [
            (CircleDynamics::One, out, PI / 10.0),
            (CircleDynamics::One, inside, -PI / 10.0),
            (CircleDynamics::Two, out, -PI / 8.0),
            (CircleDynamics::Two, inside, 0.0),
            (CircleDynamics::Three, inside, PI / 4.0),
            (CircleDynamics::Four, out, -PI / 2.0),
        ];
        for (dynamics, action, step) in rows {
            let (mut env, mut r) = env_with(dynamics, 1.0);
            let after = after_one_interaction(&mut env, &mut r, action);
            assert!(same_angle(after, 1.0 + step), "{dynamics:?}: {after}");
        }
    }

    #[test]
    fn a_move_beyond_the_arc_stops_at_the_limit() {
        let (mut env, mut r) = env_with(CircleDynamics::Three, 1.0);
        env.max_step = PI / 8.0;
        let after = after_one_interaction(&mut env, &mut r, [0.0, 0.0]);
        assert!(same_angle(after, 1.0 + PI / 8.0), "{after}");
    }

    #[test]
    fn a_random_reset_is_limited_by_the_arc_too() {
        let mut env = Tag::new(EnvConfig {
            p_switch: 0.0,
            p_reset: 1.0,
            ..EnvConfig::default()
        });
        let mut r = rng(8);
        env.reset(&mut r);
        env.dynamics = CircleDynamics::Two;
        for _ in 0..50 {
            let before = env.chase.theta;
            let after = after_one_interaction(&mut env, &mut r, [0.0, 0.0]);
            let moved = (wrap(after - before + PI) - PI).abs();
            assert!(moved <= DEFAULT_MAX_STEP + EPS, "{moved}");
        }
    }

    #[test]
    fn clamp_arc_keeps_moves_within_the_limit() {
        assert!(same_angle(clamp_arc(1.0, 2.0, FRAC_PI_2), 2.0));
        assert!(same_angle(clamp_arc(1.0, 3.0, FRAC_PI_2), 1.0 + FRAC_PI_2));
        assert!(same_angle(clamp_arc(3.0, 1.0, FRAC_PI_2), 3.0 - FRAC_PI_2));
        assert!(same_angle(
            clamp_arc(1.0, 1.0 + FRAC_PI_2, FRAC_PI_2),
            1.0 + FRAC_PI_2
        ));
    }

    #[test]
    fn clamp_arc_takes_the_shorter_way_across_zero() {
        // From just above 0 to just below 2π is a short clockwise move, allowed as it is.
        assert!(same_angle(clamp_arc(0.1, TAU - 0.1, FRAC_PI_2), TAU - 0.1));
        // From 6.0 to 1.0 is 1.28 counter-clockwise through 0: allowed.
        assert!(same_angle(clamp_arc(6.0, 1.0, FRAC_PI_2), 1.0));
        // From 0.2 to 2π − 1.5 is 1.7 clockwise through 0: stopped at 0.2 − π/2.
        let limited = clamp_arc(0.2, TAU - 1.5, FRAC_PI_2);
        assert!(same_angle(limited, 0.2 - FRAC_PI_2), "{limited}");
        assert!((0.0..TAU).contains(&limited));
        // From 6.0 to 3.0 is 3.0 clockwise: stopped at 6.0 − π/2.
        assert!(same_angle(clamp_arc(6.0, 3.0, FRAC_PI_2), 6.0 - FRAC_PI_2));
    }

    #[test]
    fn caught_means_closer_than_half_a_radius() {
        assert!(caught(0.49));
        assert!(!caught(CATCH_DISTANCE));
        assert!((distance_to(&[0.0, 0.5], PI / 2.0) - 0.5).abs() < EPS);
    }

    #[test]
    fn upper_half_means_the_person_is_above_the_centre() {
        assert!(upper_half(PI / 2.0));
        assert!(upper_half(0.1));
        assert!(!upper_half(1.5 * PI));
        assert!(!upper_half(0.0));
    }

    #[test]
    fn the_measures_describe_the_finished_hiding_place() {
        // The ego climbs to (0, 1) and the person hides there: distance 0, caught, upper half.
        let (mut env, mut r) = env_with(CircleDynamics::Four, PI / 2.0);
        play_constant(&mut env, &[0.0, 0.05]);
        let outcome = env.end_interaction(&mut r);
        assert_eq!(env.spec().measures, MEASURES);
        assert!(outcome.measures[0].abs() < 1e-5);
        assert_eq!(outcome.measures[1..], [1.0, 1.0]);
        // Now at θ = 0 and the ego stays home: √1.25 away, not caught, not upper half.
        play_constant(&mut env, &[0.0, 0.0]);
        let outcome = env.end_interaction(&mut r);
        assert!((outcome.measures[0] - 1.25f64.sqrt()).abs() < 1e-5);
        assert_eq!(outcome.measures[1..], [0.0, 0.0]);
    }

    #[test]
    fn reward_of_a_known_trajectory() {
        // Person at (0, 1); the ego climbs 0.05 per step from (0, 0.5): −100·Σ(0.5 − 0.05k) = −225.
        let (mut env, _) = env_with(CircleDynamics::One, PI / 2.0);
        let total = play_constant(&mut env, &[0.0, 0.05]);
        assert!((total + 225.0).abs() < 1e-3, "{total}");
    }

    #[test]
    fn the_oracle_sees_the_hiding_place() {
        let (env, _) = env_with(CircleDynamics::One, PI);
        let o = env.oracle();
        assert!((o[0] + 1.0).abs() < EPS && o[1].abs() < EPS);
    }
}
