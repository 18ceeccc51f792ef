//! The reward-curve classifier: one head of the discriminator ensemble on its own DrQ-v2
//! encoder, trained together (the classifier's loss trains the encoder), on observations in the
//! last-frame form (one frame repeated over the stack, as the RL's rewards see goals), with
//! DrQ-v2's random shift and the ensemble's label mixup.

use crate::autograd::no_grad;
use crate::nn::{init, Adam, AdamConfig, Optimizer, ParamStore, Weights};
use crate::ops::augment::random_shift_offsets;
use crate::ops::layout::unpack_u8;
use crate::ops::random::RandomKey;
use crate::philox::PhiloxStream;
use crate::rl::agent::shift;
use crate::rl::discriminator::{ClassifierBatch, Ensemble, EnsembleConfig, Mixup, RewardOutput};
use crate::rl::networks::{Encoder, NetworkConfig};
use crate::{Gpu, Result};

/// Frames per observation, as the RL's encoder reads them.
const FRAME_STACK: usize = 3;

/// Frames scored per forward pass.
const SCORE_ROWS: usize = 32;

/// How the classifier is trained (the paper's values in brackets).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClassifierTraining {
    /// Passes over the larger of the two sets (200).
    pub epochs: usize,
    /// Positives and negatives per step, each (32).
    pub batch: usize,
    /// Adam's learning rate of encoder and head (1e-4).
    pub lr: f32,
    /// Hidden width of the head (1024).
    pub hidden_dim: usize,
    /// Seed of the init, the batches, the shifts and the mixup.
    pub seed: u64,
}

/// The trained classifier.
pub struct RewardClassifier {
    encoder: Encoder,
    ensemble: Ensemble,
    frame: [usize; 3],
}

/// Frames [count, C, H, W] as last-frame observations [count, 3 C, H, W].
fn last_frame_stacks(frames: &[u8], frame_len: usize, picks: impl Iterator<Item = usize>) -> Vec<u8> {
    picks.flat_map(|p| frames[p * frame_len..(p + 1) * frame_len].repeat(FRAME_STACK)).collect()
}

impl RewardClassifier {
    /// Trains on `positives` against `negatives` (frames [count, C, H, W] of `frame`, both
    /// non-empty) and returns the classifier with the mean loss of the last epoch.
    pub fn train(
        gpu: &Gpu,
        frame: [usize; 3],
        positives: &[u8],
        negatives: &[u8],
        training: &ClassifierTraining,
    ) -> Result<(Self, f32)> {
        let [c, h, w] = frame;
        let frame_len = c * h * w;
        let networks = NetworkConfig {
            obs: [c * FRAME_STACK, h, w],
            action_dim: 1,
            conv_channels: NetworkConfig::DRQ_V2_CONV_CHANNELS,
            feature_dim: NetworkConfig::DRQ_V2_FEATURE_DIM,
            hidden_dim: training.hidden_dim,
        };
        let mut store = ParamStore::new(gpu, training.seed, init::drq_v2);
        let encoder = Encoder::load(&mut Weights::new(&mut store).at("encoder"), &networks)?;
        let mut encoder_optimizer = Adam::new(AdamConfig::adam(training.lr));
        let config = EnsembleConfig {
            heads: 1,
            in_dim: encoder.repr_dim,
            hidden_dim: training.hidden_dim,
            lr: training.lr,
            seed: training.seed,
        };
        let rows = training.batch.max(1);
        let mut ensemble = Ensemble::new(gpu, config, 2 * rows)?;
        let (p, n) = (positives.len() / frame_len, negatives.len() / frame_len);
        let steps_per_epoch = p.max(n).div_ceil(rows);
        // DrQ-v2's 4-pixel pad at 84x84, scaled with the side.
        let pad = (4 * h / 84).max(1);
        let mut rng = PhiloxStream::new(training.seed, 11);
        let mut last_epoch_loss = 0.0;
        let mut step = 0u64;
        for _ in 0..training.epochs {
            let (pos_order, neg_order) = (permutation(p, &mut rng), permutation(n, &mut rng));
            let mut epoch_loss = 0.0;
            for s in 0..steps_per_epoch {
                let pick = |order: &[usize]| -> Vec<usize> {
                    (0..rows).map(|j| order[(s * rows + j) % order.len()]).collect()
                };
                let batch = [
                    last_frame_stacks(positives, frame_len, pick(&pos_order).into_iter()),
                    last_frame_stacks(negatives, frame_len, pick(&neg_order).into_iter()),
                ];
                let mut features = Vec::with_capacity(2);
                for (k, bytes) in batch.iter().enumerate() {
                    let pixels = unpack_u8(gpu, bytes, [rows, c * FRAME_STACK, h, w])?;
                    let key = RandomKey { seed: training.seed, stream: (1 << 42) + 2 * step + k as u64 };
                    features.push(encoder.forward(&shift(
                        &pixels,
                        &random_shift_offsets(gpu, rows, pad, key)?,
                        pad,
                    )?)?);
                }
                let mixup = Mixup::draw(1, 2 * rows, &mut rng);
                let batch = ClassifierBatch { positives: &features[0], negatives: &features[1] };
                let (loss, grads) = ensemble.train_step(&batch, &mixup)?;
                encoder_optimizer.step(&store, &grads)?;
                epoch_loss += loss.to_scalar()?;
                step += 1;
            }
            last_epoch_loss = epoch_loss / steps_per_epoch.max(1) as f32;
        }
        Ok((Self { encoder, ensemble, frame }, last_epoch_loss))
    }

    /// The reward (l_pos - l_neg) of each frame of `frames` [count, C, H, W].
    pub fn score(&self, frames: &[u8]) -> Result<Vec<f32>> {
        let [c, h, w] = self.frame;
        let frame_len = c * h * w;
        let count = frames.len() / frame_len;
        let mut scores = Vec::with_capacity(count);
        for start in (0..count).step_by(SCORE_ROWS) {
            let rows = SCORE_ROWS.min(count - start);
            let bytes = last_frame_stacks(frames, frame_len, start..start + rows);
            let reward = no_grad(|| {
                let pixels = unpack_u8(self.ensemble.store.gpu(), &bytes, [rows, c * FRAME_STACK, h, w])?;
                self.ensemble.reward(&self.encoder.forward(&pixels)?, RewardOutput::Logit)
            })?;
            scores.extend(reward.to_vec_f32()?);
        }
        Ok(scores)
    }
}

/// A uniformly random order of 0..n (Fisher-Yates).
fn permutation(n: usize, rng: &mut PhiloxStream) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.below(i + 1));
    }
    order
}
