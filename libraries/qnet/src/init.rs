//! Seeded parameter initialisation.
//!
//! libtorch's random generator is global to the process: two networks built at once on two
//! threads (the learner's online and target nets, tests in parallel) would interleave its draws.
//! Drawing from a private generator instead makes a network a pure function of its seed.

use tch::{Kind, Tensor, nn};

/// SplitMix64: tiny, well mixed, and fully determined by its seed.
pub(crate) struct SeededInit {
    state: u64,
}

impl SeededInit {
    pub(crate) fn new(seed: i64) -> Self {
        Self {
            state: u64::from_ne_bytes(seed.to_ne_bytes()) ^ 0x5eed_5eed_5eed_5eed,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[-bound, bound)`.
    fn uniform(&mut self, bound: f64) -> f32 {
        // The top 53 bits give a uniform double in [0, 1).
        let unit = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        ((2.0 * unit - 1.0) * bound) as f32
    }

    /// A trainable variable `name` under `path`, uniform in `[-bound, bound)`.
    pub(crate) fn uniform_var(
        &mut self,
        path: &nn::Path<'_>,
        name: &str,
        dims: &[i64],
        bound: f64,
    ) -> Tensor {
        let numel: i64 = dims.iter().product();
        let values: Vec<f32> = (0..numel).map(|_| self.uniform(bound)).collect();
        path.var_copy(name, &Tensor::from_slice(&values).view(dims))
    }
}

/// A dense layer whose parameters live in a [`nn::VarStore`], initialised like PyTorch's
/// `nn.Linear` (uniform in ±1/√fan_in) but from a [`SeededInit`].
#[derive(Debug)]
pub(crate) struct Dense {
    weight: Tensor,
    bias: Option<Tensor>,
}

impl Dense {
    pub(crate) fn new(
        init: &mut SeededInit,
        path: &nn::Path<'_>,
        inputs: usize,
        outputs: usize,
        bias: bool,
    ) -> Self {
        let bound = 1.0 / (inputs as f64).sqrt();
        let weight = init.uniform_var(path, "weight", &[dim(outputs), dim(inputs)], bound);
        let bias = bias.then(|| init.uniform_var(path, "bias", &[dim(outputs)], bound));
        Self { weight, bias }
    }

    pub(crate) fn forward(&self, x: &Tensor) -> Tensor {
        x.linear(&self.weight, self.bias.as_ref())
    }

    /// Two layers of the same shape over the same input in one matrix product (a fifth faster
    /// than two, backward included, at the sizes of this network).
    pub(crate) fn forward_pair(first: &Dense, second: &Dense, x: &Tensor) -> (Tensor, Tensor) {
        let (Some(b1), Some(b2)) = (&first.bias, &second.bias) else {
            return (first.forward(x), second.forward(x));
        };
        let weight = Tensor::cat(&[&first.weight, &second.weight], 0);
        let both = x.linear(&weight, Some(Tensor::cat(&[b1, b2], 0)));
        let outputs = first.weight.size()[0];
        (
            both.narrow(-1, 0, outputs),
            both.narrow(-1, outputs, outputs),
        )
    }
}

/// A size as libtorch's `i64`; sizes are small configuration values, far below `i64::MAX`.
pub(crate) fn dim(n: usize) -> i64 {
    i64::try_from(n).unwrap_or(i64::MAX)
}

/// The float kind on the CPU, the only place this network runs.
pub(crate) const FLOAT_CPU: (Kind, tch::Device) = (Kind::Float, tch::Device::Cpu);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_depend_only_on_the_seed() {
        let draw = |seed| {
            let mut init = SeededInit::new(seed);
            (0..64).map(|_| init.uniform(1.0)).collect::<Vec<_>>()
        };
        assert_eq!(draw(7), draw(7));
        assert_ne!(draw(7), draw(8));
        let values = draw(1);
        assert!(values.iter().all(|v| (-1.0..1.0).contains(v)));
        let mean = values.iter().sum::<f32>() / 64.0;
        assert!(mean.abs() < 0.3, "mean {mean}");
    }
}
