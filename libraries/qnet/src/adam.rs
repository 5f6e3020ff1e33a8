//! Adam whose moments can be saved and restored, for a training that resumes exactly.
//!
//! tch 0.27 wraps libtorch's `torch::optim::Adam` behind an opaque handle: its C API
//! (`torch_api.h`: `ato_adam`, `ato_add_parameters`, `ato_set_learning_rate`, `ato_zero_grad`,
//! `ato_step`, `ato_free`) has no call that reads or writes the optimiser's state, so a checkpoint
//! of it cannot hold the moments. This is the same update as libtorch's Adam (no weight decay, no
//! AMSGrad), step for step: per parameter with a gradient, `t += 1`,
//! `m = β₁m + (1 − β₁)g`, `v = β₂v + (1 − β₂)g²`,
//! `p −= lr/(1 − β₁ᵗ) · m / (√v/√(1 − β₂ᵗ) + ε)`; a parameter without a gradient is skipped and
//! keeps its count. Its state is plain named tensors ([`Adam::to_bytes`]).

use std::collections::HashMap;
use std::io::Cursor;

use tch::{Device, Kind, Tensor, nn};

use crate::error::QNetError;

/// β₁, β₂ and ε of libtorch's (and tch's) default Adam.
const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPS: f64 = 1e-8;

/// One parameter and its moments.
struct Slot {
    name: String,
    param: Tensor,
    m: Tensor,
    v: Tensor,
    steps: i64,
}

/// Adam over the trainable variables of one [`nn::VarStore`].
pub struct Adam {
    lr: f64,
    slots: Vec<Slot>,
}

impl std::fmt::Debug for Adam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Adam")
            .field("lr", &self.lr)
            .field("parameters", &self.slots.len())
            .finish_non_exhaustive()
    }
}

impl Adam {
    /// Fresh moments (zero, no steps) for every trainable variable of `vs`, at rate `lr`.
    pub fn new(vs: &nn::VarStore, lr: f64) -> Result<Self, QNetError> {
        let mut vars: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| t.requires_grad())
            .collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let slots = vars
            .into_iter()
            .map(|(name, param)| {
                Ok(Slot {
                    m: param.f_zeros_like()?,
                    v: param.f_zeros_like()?,
                    name,
                    param,
                    steps: 0,
                })
            })
            .collect::<Result<_, QNetError>>()?;
        Ok(Self { lr, slots })
    }

    /// Changes the learning rate (for a schedule).
    pub fn set_lr(&mut self, lr: f64) {
        self.lr = lr;
    }

    /// Zeroes every parameter's gradient.
    pub fn zero_grad(&mut self) {
        for s in &mut self.slots {
            s.param.zero_grad();
        }
    }

    /// One update of every parameter that has a gradient.
    pub fn step(&mut self) -> Result<(), QNetError> {
        let lr = self.lr;
        tch::no_grad(|| {
            for s in &mut self.slots {
                let grad = s.param.grad();
                if !grad.defined() {
                    continue;
                }
                s.steps += 1;
                let t = s.steps as i32;
                let bias1 = 1.0 - BETA1.powi(t);
                let bias2 = 1.0 - BETA2.powi(t);
                let _ = s.m.f_mul_scalar_(BETA1)?;
                let _ = s.m.f_add_(&grad.f_mul_scalar(1.0 - BETA1)?)?;
                let _ = s.v.f_mul_scalar_(BETA2)?;
                let _ = s.v.f_add_(&grad.f_square()?.f_mul_scalar(1.0 - BETA2)?)?;
                let denom =
                    s.v.f_sqrt()?
                        .f_div_scalar(bias2.sqrt())?
                        .f_add_scalar(EPS)?;
                let update = s.m.f_div(&denom)?.f_mul_scalar(-lr / bias1)?;
                let _ = s.param.f_add_(&update)?;
            }
            Ok(())
        })
    }

    /// The moments and step counts as named tensors in libtorch's archive format:
    /// `<name>.m`, `<name>.v`, `<name>.steps` per parameter.
    pub fn to_bytes(&self) -> Result<Vec<u8>, QNetError> {
        let mut named: Vec<(String, Tensor)> = Vec::with_capacity(3 * self.slots.len());
        for s in &self.slots {
            named.push((format!("{}.m", s.name), s.m.shallow_clone()));
            named.push((format!("{}.v", s.name), s.v.shallow_clone()));
            named.push((format!("{}.steps", s.name), Tensor::from(s.steps)));
        }
        let mut bytes = Vec::new();
        Tensor::save_multi_to_stream(&named, &mut bytes)?;
        Ok(bytes)
    }

    /// Restores [`to_bytes`](Self::to_bytes) output. All or nothing: bytes that do not hold
    /// exactly this optimiser's parameters, of their shapes, leave it unchanged and are an error.
    pub fn load_bytes(&mut self, bytes: &[u8]) -> Result<(), QNetError> {
        let loaded =
            Tensor::load_multi_from_stream_with_device(Cursor::new(bytes.to_vec()), Device::Cpu)?;
        let mut by_name: HashMap<String, Tensor> = loaded.into_iter().collect();
        if by_name.len() != 3 * self.slots.len() {
            return Err(QNetError::Weights(format!(
                "optimiser state of {} tensors, expected {}",
                by_name.len(),
                3 * self.slots.len()
            )));
        }
        let mut restored = Vec::with_capacity(self.slots.len());
        for s in &self.slots {
            let mut take = |suffix: &str| {
                by_name
                    .remove(&format!("{}.{suffix}", s.name))
                    .ok_or_else(|| QNetError::Weights(format!("missing {}.{suffix}", s.name)))
            };
            let (m, v, steps) = (take("m")?, take("v")?, take("steps")?);
            for (what, t) in [("m", &m), ("v", &v)] {
                if t.size() != s.param.size() || t.f_kind()? != Kind::Float {
                    return Err(QNetError::Weights(format!(
                        "{}.{what} is {:?} {:?}, expected Float {:?}",
                        s.name,
                        t.f_kind()?,
                        t.size(),
                        s.param.size()
                    )));
                }
            }
            let steps = steps.f_int64_value(&[])?;
            if steps < 0 {
                return Err(QNetError::Weights(format!("{}.steps is {steps}", s.name)));
            }
            restored.push((m, v, steps));
        }
        for (s, (m, v, steps)) in self.slots.iter_mut().zip(restored) {
            s.m = m;
            s.v = v;
            s.steps = steps;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::{Module, OptimizerConfig};

    /// Numbers in [-0.5, 0.5] that depend only on `seed`: libtorch's generator is one per
    /// process, and the tests running beside these draw from it too.
    fn fixed(shape: &[i64], seed: i64) -> Tensor {
        let n: i64 = shape.iter().product();
        let values: Vec<f32> = (0..n)
            .map(|k| (0.5 * ((k as f64 + 1.0) * (seed as f64 + 1.618)).sin()) as f32)
            .collect();
        Tensor::from_slice(&values).reshape(shape)
    }

    /// A small network, its weights fixed by `seed`, and a fixed regression problem.
    fn net(seed: i64) -> (nn::VarStore, nn::Sequential) {
        let vs = nn::VarStore::new(Device::Cpu);
        let root = vs.root();
        let seq = nn::seq()
            .add(nn::linear(&root / "l1", 6, 16, Default::default()))
            .add_fn(|x| x.tanh())
            .add(nn::linear(&root / "l2", 16, 3, Default::default()));
        tch::no_grad(|| {
            let mut variables: Vec<_> = vs.variables().into_iter().collect();
            variables.sort_by(|a, b| a.0.cmp(&b.0));
            for (k, (_, mut t)) in variables.into_iter().enumerate() {
                t.copy_(&fixed(&t.size(), seed * 16 + k as i64));
            }
        });
        (vs, seq)
    }

    fn data() -> (Tensor, Tensor) {
        (fixed(&[32, 6], 99), fixed(&[32, 3], 100))
    }

    fn loss(seq: &nn::Sequential, x: &Tensor, y: &Tensor) -> Tensor {
        (seq.forward(x) - y).square().mean(Kind::Float)
    }

    fn max_diff(a: &nn::VarStore, b: &nn::VarStore) -> f64 {
        let (a, b) = (a.variables(), b.variables());
        a.iter()
            .map(|(n, t)| f64::try_from((t - &b[n]).abs().max()).unwrap())
            .fold(0.0, f64::max)
    }

    fn steps(adam: &mut Adam, seq: &nn::Sequential, n: usize, lr: impl Fn(usize) -> f64) {
        let (x, y) = data();
        for i in 0..n {
            adam.set_lr(lr(i));
            adam.zero_grad();
            loss(seq, &x, &y).backward();
            adam.step().unwrap();
        }
    }

    #[test]
    #[allow(clippy::float_cmp)] // bit for bit is the claim
    fn it_is_libtorchs_adam() {
        let (x, y) = data();
        let (vs_ours, seq_ours) = net(5);
        let (vs_torch, seq_torch) = net(5);
        assert_eq!(max_diff(&vs_ours, &vs_torch), 0.0);
        let mut ours = Adam::new(&vs_ours, 1e-2).unwrap();
        let mut torch = nn::Adam::default().build(&vs_torch, 1e-2).unwrap();
        for i in 0..200 {
            let lr = 1e-2 * 0.99f64.powi(i);
            ours.set_lr(lr);
            torch.set_lr(lr);
            ours.zero_grad();
            loss(&seq_ours, &x, &y).backward();
            ours.step().unwrap();
            torch.zero_grad();
            loss(&seq_torch, &x, &y).backward();
            torch.step();
        }
        // Separate ops round differently from libtorch's fused ones: within float error.
        let diff = max_diff(&vs_ours, &vs_torch);
        assert!(diff < 1e-5, "{diff}");
        // The control: plain SGD at the same rates ends far from Adam.
        let (vs_sgd, seq_sgd) = net(5);
        let mut sgd = nn::Sgd::default().build(&vs_sgd, 1e-2).unwrap();
        for _ in 0..200 {
            sgd.zero_grad();
            loss(&seq_sgd, &x, &y).backward();
            sgd.step();
        }
        assert!(max_diff(&vs_sgd, &vs_torch) > 1e-2);
    }

    #[test]
    #[allow(clippy::float_cmp)] // bit for bit is the claim
    fn restored_moments_continue_exactly() {
        let lr = |i: usize| 1e-2 / (1.0 + i as f64);
        // Uninterrupted: 60 steps.
        let (vs_a, seq_a) = net(7);
        let mut a = Adam::new(&vs_a, 1e-2).unwrap();
        steps(&mut a, &seq_a, 60, lr);
        // Interrupted after 30: weights and moments saved, restored into a new network.
        let (vs_b, seq_b) = net(7);
        let mut b = Adam::new(&vs_b, 1e-2).unwrap();
        steps(&mut b, &seq_b, 30, lr);
        let mut weights = Vec::new();
        vs_b.save_to_stream(&mut weights).unwrap();
        let moments = b.to_bytes().unwrap();
        let (mut vs_c, seq_c) = net(123);
        vs_c.load_from_stream(Cursor::new(weights.clone())).unwrap();
        let mut c = Adam::new(&vs_c, 1e-2).unwrap();
        c.load_bytes(&moments).unwrap();
        steps(&mut c, &seq_c, 30, |i| lr(i + 30));
        assert_eq!(
            max_diff(&vs_a, &vs_c),
            0.0,
            "the resumed run is the uninterrupted one"
        );
        // The control: the same resume with fresh moments (what a checkpoint without them gives).
        let (mut vs_d, seq_d) = net(123);
        vs_d.load_from_stream(Cursor::new(weights)).unwrap();
        let mut d = Adam::new(&vs_d, 1e-2).unwrap();
        steps(&mut d, &seq_d, 30, |i| lr(i + 30));
        assert!(max_diff(&vs_a, &vs_d) > 1e-4, "{}", max_diff(&vs_a, &vs_d));
    }

    #[test]
    fn foreign_state_is_refused_whole() {
        let (vs, _) = net(1);
        let mut adam = Adam::new(&vs, 1e-3).unwrap();
        let good = adam.to_bytes().unwrap();
        let (vs_other, _) = {
            tch::manual_seed(1);
            let vs = nn::VarStore::new(Device::Cpu);
            let l = nn::linear(vs.root() / "l1", 6, 8, Default::default());
            (vs, l)
        };
        let other = Adam::new(&vs_other, 1e-3).unwrap().to_bytes().unwrap();
        assert!(adam.load_bytes(&other).is_err());
        assert!(adam.load_bytes(b"not an archive").is_err());
        adam.load_bytes(&good).unwrap();
    }
}
