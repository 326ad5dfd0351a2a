//! A slow copy of a network that follows it by a share of the way each update (`rep_tau`), for
//! the policy and critics to read their latents from.

use burn::module::Module;

use super::sac::polyak::polyak;

/// The slow copy of a network, without autodiff; `None` when it is off (`tau` 0), and the
/// network is read as it is.
pub struct SlowCopy<M> {
    copy: Option<Box<M>>,
    tau: f64,
}

impl<M: Module + Clone> SlowCopy<M> {
    /// A copy of `nets` that will follow them by `tau` each [`SlowCopy::follow`]; none for 0.
    pub fn new(nets: &M, tau: f64) -> Self {
        Self {
            copy: (tau > 0.0).then(|| Box::new(nets.valid())),
            tau,
        }
    }

    /// The networks to read latents from, without autodiff: the copy, or `nets` themselves.
    pub fn reader(&self, nets: &M) -> M {
        self.copy
            .as_deref()
            .cloned()
            .unwrap_or_else(|| nets.valid())
    }

    /// Moves the copy, if any, `tau` of the way to `nets`.
    pub fn follow(&mut self, nets: &M) {
        if let Some(copy) = self.copy.take() {
            self.copy = Some(Box::new(polyak(*copy, nets, self.tau)));
        }
    }

    /// The copy, if any (for checkpoints).
    pub fn copy(&self) -> Option<&M> {
        self.copy.as_deref()
    }

    /// Replaces the copy, if there is one, by `load(copy)` (for checkpoints).
    pub fn load(&mut self, load: impl FnOnce(M) -> anyhow::Result<M>) -> anyhow::Result<()> {
        if let Some(copy) = self.copy.take() {
            self.copy = Some(Box::new(load(*copy)?));
        }
        Ok(())
    }
}
