//! The reward model: an ensemble of classifiers, each an MLP [features -> hidden -> 2] on the
//! agent's encoder output, trained to tell goal images (positives) from the agent's recent
//! observations (negatives) with label mixup on the features. All heads run as one batched
//! product: weights [heads, in, out], features broadcast over the heads. The first layer is split
//! along its input into column chunks (see [`ColumnChunks`]) whose partial products are summed, so
//! neither its weight nor the mixed features ever need one buffer larger than the adapter allows.

use serde::{Deserialize, Serialize};

use crate::autograd::no_grad;
use crate::nn::{init::Init, Adam, AdamConfig, Optimizer, ParamStore, Weights};
use crate::ops::index::index_select;
use crate::ops::layout::narrow;
use crate::ops::matmul::matmul;
use crate::ops::softmax::{log_softmax, softmax};
use crate::ops::Activation;
use crate::philox::PhiloxStream;
use crate::{Gpu, Result, Tensor};

pub use super::chunks::ColumnChunks;

/// What an observation's reward is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum RewardOutput {
    /// l_pos - l_neg, the paper's "positive logits" (default).
    #[default]
    Logit,
    /// softmax(l)_pos, the positive class's probability.
    Prob,
}

/// Ensemble sizes (the paper's values in brackets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnsembleConfig {
    /// Classifiers (10).
    pub heads: usize,
    /// Width of the encoder features they read.
    pub in_dim: usize,
    /// Hidden width (1024).
    pub hidden_dim: usize,
    /// Adam's learning rate ([`Self::PAPER_LR`]).
    pub lr: f32,
    /// Seed of the init.
    pub seed: u64,
}

impl EnsembleConfig {
    /// The paper's learning rate of the classifiers' Adam.
    pub const PAPER_LR: f32 = 1e-4;
}

/// The classifier ensemble and its optimiser.
pub struct Ensemble {
    /// Sizes.
    pub config: EnsembleConfig,
    /// The parameters: the first layer's weight "w1" [heads, in, hidden] when it is one chunk, else
    /// "w1.0", "w1.1", ... [heads, chunk width, hidden] in column order; "b1" [heads, 1, hidden],
    /// "w2" [heads, hidden, 2], "b2" [heads, 1, 2].
    pub store: ParamStore,
    /// Adam over the store.
    pub optimizer: Adam,
    /// The first layer's column chunks.
    pub chunks: ColumnChunks,
    w1: Vec<Tensor>,
    b1: Tensor,
    w2: Tensor,
    b2: Tensor,
}

/// One classifier round's inputs: features of positives and negatives (same count each).
pub struct ClassifierBatch<'a> {
    /// Encoder features of goal images, [B, in].
    pub positives: &'a Tensor,
    /// Encoder features of recent observations, [B, in].
    pub negatives: &'a Tensor,
}

/// Mixup of a batch: for each head a partner permutation and a weight λ ~ Beta(1, 1) = U(0, 1).
pub struct Mixup {
    /// For head e and row i, the row mixed in: [heads * rows] u32.
    pub partners: Vec<u32>,
    /// λ of each head.
    pub lambdas: Vec<f32>,
}

impl Mixup {
    /// Draws a mixup of `rows` rows for `heads` heads from `rng`.
    pub fn draw(heads: usize, rows: usize, rng: &mut PhiloxStream) -> Self {
        let mut partners = Vec::with_capacity(heads * rows);
        for _ in 0..heads {
            let mut perm: Vec<u32> = (0..rows as u32).collect();
            for i in (1..rows).rev() {
                perm.swap(i, rng.below(i + 1));
            }
            partners.extend(perm);
        }
        Self { partners, lambdas: (0..heads).map(|_| rng.uniform()).collect() }
    }

    /// λ x + (1 - λ) x[partner] per head: x [rows, D] -> [heads, rows, D].
    pub fn apply(&self, x: &Tensor) -> Result<Tensor> {
        let heads = self.lambdas.len();
        let (rows, d) = (x.dims()[0], x.dims()[1]);
        let ids = Tensor::from_u32(x.gpu(), &self.partners, [heads * rows])?;
        let partners = index_select(x, 0, &ids)?.reshape([heads, rows, d])?;
        let lambda = Tensor::from_f32(x.gpu(), &self.lambdas, [heads, 1, 1])?;
        let rest: Vec<f32> = self.lambdas.iter().map(|l| 1.0 - l).collect();
        let rest = Tensor::from_f32(x.gpu(), &rest, [heads, 1, 1])?;
        x.reshape([1, rows, d])?.mul(&lambda)?.add(&partners.mul(&rest)?)
    }
}

impl Ensemble {
    /// A fresh ensemble whose training steps mix up to `rows` rows (positives + negatives), its first
    /// layer in as few chunks as the adapter's storage binding limit allows.
    pub fn new(gpu: &Gpu, config: EnsembleConfig, rows: usize) -> Result<Self> {
        let limit = gpu.limits().max_storage_buffer_binding_size;
        let chunks = ColumnChunks::fitting(limit, config.heads, config.hidden_dim, rows, config.in_dim)?;
        Self::with_chunks(gpu, config, chunks)
    }

    /// A fresh ensemble with the first layer in `chunks`: each head's weights
    /// U(-1/sqrt(fan_in), 1/sqrt(fan_in)) from its own Philox stream (PyTorch's Linear default),
    /// biases zero. The values are those of the unsplit layer for any chunking: the chunk holding
    /// columns [start, start + width) takes the whole weight's stream at those columns.
    pub fn with_chunks(gpu: &Gpu, config: EnsembleConfig, chunks: ColumnChunks) -> Result<Self> {
        let mut store = ParamStore::new(gpu, config.seed, |_, _| Init::Constant(0.0));
        let (e, i, h) = (config.heads, config.in_dim, config.hidden_dim);
        let uniform = |name: &str, fan_in: usize, index: usize| {
            let bound = 1.0 / (fan_in as f32).sqrt();
            let stream = crate::nn::init::stream_of(name);
            (crate::philox::uniform_at(index as u64, config.seed, stream) * 2.0 - 1.0) * bound
        };
        let names: Vec<String> = match chunks.count() {
            1 => vec!["w1".into()],
            count => (0..count).map(|c| format!("w1.{c}")).collect(),
        };
        let mut w = Weights::new(&mut store);
        let w1 = names
            .iter()
            .zip(chunks.ranges())
            .map(|(name, (_, width))| w.get(name, &[e, width, h]))
            .collect::<Result<Vec<_>>>()?;
        let b1 = w.get("b1", &[e, 1, h])?;
        let w2 = w.get("w2", &[e, h, 2])?;
        let b2 = w.get("b2", &[e, 1, 2])?;
        for (name, (start, width)) in names.iter().zip(chunks.ranges()) {
            let values: Vec<f32> = (0..e * width * h)
                .map(|k| {
                    let (head, row, col) = (k / (width * h), k / h % width, k % h);
                    uniform("w1", i, (head * i + start + row) * h + col)
                })
                .collect();
            store.write(name, &values)?;
        }
        let w2_values: Vec<f32> = (0..e * h * 2).map(|k| uniform("w2", h, k)).collect();
        store.write("w2", &w2_values)?;
        Ok(Self { optimizer: Adam::new(AdamConfig::adam(config.lr)), config, store, chunks, w1, b1, w2, b2 })
    }

    /// Logits [heads, rows, 2] for features [rows, in] (shared by all heads) or [heads, rows, in].
    pub fn logits(&self, features: &Tensor) -> Result<Tensor> {
        let axis = features.rank() - 1;
        self.head_outputs(|start, width| {
            let x = self.columns(features, axis, start, width)?;
            if x.rank() == 2 {
                x.reshape([1, x.dims()[0], width])
            } else {
                Ok(x)
            }
        })
    }

    /// Columns [start, start + width) of `x` along `axis`; `x` itself when that is all of them.
    fn columns(&self, x: &Tensor, axis: usize, start: usize, width: usize) -> Result<Tensor> {
        if width == x.dims()[axis] {
            Ok(x.clone())
        } else {
            narrow(x, axis as isize, start, width)
        }
    }

    /// The logits from each chunk's input (`chunk_input(start, width)`, [heads or 1, rows, width]):
    /// the chunks' partial products summed, then the bias, ReLU and the second layer.
    fn head_outputs(&self, chunk_input: impl Fn(usize, usize) -> Result<Tensor>) -> Result<Tensor> {
        let mut pre = None;
        for ((start, width), w1) in self.chunks.ranges().zip(&self.w1) {
            let part = matmul(&chunk_input(start, width)?, w1)?;
            pre = Some(match pre {
                None => part,
                Some(sum) => part.add(&sum)?,
            });
        }
        let h = pre.expect("at least one chunk").add(&self.b1)?.activate(Activation::Relu)?;
        matmul(&h, &self.w2)?.add(&self.b2)
    }

    /// The reward of each observation: the heads' mean of `output`, [rows, 1].
    pub fn reward(&self, features: &Tensor, output: RewardOutput) -> Result<Tensor> {
        no_grad(|| {
            let logits = self.logits(features)?;
            let rows = features.dims()[features.rank() - 2];
            let per_head = match output {
                RewardOutput::Logit => {
                    let sign = Tensor::from_f32(features.gpu(), &[-1.0, 1.0], [1, 1, 2])?;
                    logits.mul(&sign)?.sum(-1, false)?
                }
                RewardOutput::Prob => {
                    let pick = Tensor::from_f32(features.gpu(), &[0.0, 1.0], [1, 1, 2])?;
                    softmax(&logits)?.mul(&pick)?.sum(-1, false)?
                }
            };
            per_head.mean(0, false)?.reshape([rows, 1])
        })
    }

    /// The soft cross-entropy of one mixed-up round, summed over heads (each head's mean over
    /// rows), before the step: positives labelled 1, negatives 0.
    pub fn loss(&self, batch: &ClassifierBatch<'_>, mixup: &Mixup) -> Result<Tensor> {
        let rows = batch.positives.dims()[0] + batch.negatives.dims()[0];
        let x = crate::ops::layout::concat(&[batch.positives, batch.negatives], 0)?;
        let labels: Vec<f32> =
            (0..rows).flat_map(|r| if r < batch.positives.dims()[0] { [0.0, 1.0] } else { [1.0, 0.0] }).collect();
        let labels = Tensor::from_f32(x.gpu(), &labels, [rows, 2])?;
        let mixed_y = no_grad(|| mixup.apply(&labels))?;
        let logits = self.head_outputs(|start, width| mixup.apply(&self.columns(&x, 1, start, width)?))?;
        let log_p = log_softmax(&logits)?;
        log_p.mul(&mixed_y)?.sum(-1, false)?.mean(1, false)?.sum(0, false)?.neg()
    }

    /// One training step on a round: the loss, backward, and Adam on the ensemble (the encoder's
    /// gradients, if its features were tracked, are left in the returned store).
    pub fn train_step(
        &mut self,
        batch: &ClassifierBatch<'_>,
        mixup: &Mixup,
    ) -> Result<(Tensor, crate::autograd::Gradients)> {
        let loss = self.loss(batch, mixup)?;
        let grads = loss.backward()?;
        self.optimizer.step(&self.store, &grads)?;
        Ok((loss.detach(), grads))
    }

    /// Fraction of `features` [rows, in] the ensemble's mean logit puts on the side of `positive`.
    pub fn accuracy(&self, features: &Tensor, positive: bool) -> Result<f32> {
        let margins = self.reward(features, RewardOutput::Logit)?.to_vec_f32()?;
        let right = margins.iter().filter(|&&m| if positive { m > 0.0 } else { m <= 0.0 }).count();
        Ok(right as f32 / margins.len().max(1) as f32)
    }
}
