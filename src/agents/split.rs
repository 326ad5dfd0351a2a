//! Two-thread updates: the helper thread that runs one half of each split step, the per-thread
//! graph leaves a half's graph starts from, and the sum of the halves' gradients.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::prelude::*;

use super::nets::{count_multiply_adds, flush_subnormals, multiply_adds};

/// Adds one set of a module's gradients to another, parameter by parameter.
struct AddGrads {
    from: GradientsParams,
    into: GradientsParams,
}

impl ModuleVisitor for AddGrads {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        match (
            self.into.remove::<D>(param.id),
            self.from.remove::<D>(param.id),
        ) {
            (Some(a), Some(b)) => self.into.register(param.id, a + b),
            (Some(g), None) | (None, Some(g)) => self.into.register(param.id, g),
            (None, None) => {}
        }
    }
}

/// `a + b` for every parameter of `module` (the others of `a` stay as they are; a parameter
/// in one set only keeps its gradient).
pub(super) fn add_grads<M: Module>(
    module: &M,
    a: GradientsParams,
    b: GradientsParams,
) -> GradientsParams {
    let mut add = AddGrads { from: b, into: a };
    module.visit(&mut add);
    add.into
}

/// The module with the same weights and parameter ids as new graph leaves (no copy).
pub(super) fn own_leaves<M: Module>(module: &M) -> M {
    struct Leaves;
    impl ModuleMapper for Leaves {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let grad = param.is_require_grad();
            param.map(|t| {
                let t = Tensor::from_inner(t.inner());
                if grad { t.require_grad() } else { t }
            })
        }
    }
    module.clone().map(&mut Leaves)
}

/// `f(0)` on this thread and `f(1)` on the helper thread ([`helper`]), side by side. The
/// helper's [`multiply_adds`] for `f(1)` count on this thread.
pub(super) fn on_two_threads<T: Send>(f: impl Fn(usize) -> T + Sync) -> [T; 2] {
    let mut second = None;
    let first = helper().in_place_scope(|scope| {
        scope.spawn(|_| {
            let before = multiply_adds();
            let out = f(1);
            second = Some((out, multiply_adds() - before));
        });
        f(0)
    });
    let (out, products) = second.expect("the helper thread's half");
    count_multiply_adds(products);
    [first, out]
}

/// The one thread that runs the second half of every two-thread update, for the life of the
/// process, with subnormal floats flushed as on the updating thread ([`flush_subnormals`]).
/// Agents updating with two threads at once in one process share it: their second halves
/// take turns (the study server's robots update with one thread each).
///
/// A thread spawned per split step (four a SAC update) costs 0.8–1.2 ms of system time per
/// update against 0.4 with this thread (`rili bench update --method sac
/// --threads 2`, 600 updates).
fn helper() -> &'static rayon::ThreadPool {
    static HELPER: std::sync::OnceLock<rayon::ThreadPool> = std::sync::OnceLock::new();
    HELPER.get_or_init(|| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .thread_name(|_| "rili-update-helper".to_string())
            .start_handler(|_| flush_subnormals())
            .build()
            .expect("the update's helper thread starts")
    })
}
