//! The Polyak average of a target network, parameter by parameter and with no graph.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::prelude::*;

/// Collects a module's parameters, flattened and without autodiff.
struct CollectParams {
    out: Vec<Tensor<1>>,
}

impl ModuleVisitor for CollectParams {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().inner();
        let n = t.shape().num_elements();
        self.out.push(t.reshape([n]));
    }
}

/// Blends every parameter with the matching one of another module of the same structure.
struct PolyakMapper {
    src: std::vec::IntoIter<Tensor<1>>,
    tau: f64,
}

impl ModuleMapper for PolyakMapper {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let src = self.src.next().expect("module structures differ");
        let tau = self.tau;
        param.map(|t| {
            let dims = t.dims();
            t.mul_scalar(1.0 - tau) + src.reshape(dims).mul_scalar(tau)
        })
    }
}

/// `target ← (1 − τ)·target + τ·online`, parameter by parameter, with no graph.
pub fn polyak<M: Module>(target: M, online: &M, tau: f64) -> M {
    let mut collect = CollectParams { out: Vec::new() };
    online.visit(&mut collect);
    target.map(&mut PolyakMapper {
        src: collect.out.into_iter(),
        tau,
    })
}
