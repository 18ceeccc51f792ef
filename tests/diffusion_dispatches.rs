//! The dispatch budget of a classifier-free-guided U-Net call with SD-1.5's architecture: every
//! dispatch costs a bind group and a compute pass whatever its size, so their count bounds a
//! step's overhead on a GPU. The architecture is SD-1.5's published config (blocks, layers,
//! heads, attention kinds); only the widths are narrowed, which changes no dispatch, so the call
//! runs in a second on the software adapter.

use lfvoid::autograd::no_grad;
use lfvoid::diffusion::config::UNetConfig;
use lfvoid::diffusion::control::AttentionHook;
use lfvoid::diffusion::unet::UNet2DConditionModel;
use lfvoid::nn::{Init, ParamStore, Weights};
use lfvoid::ops::random::{random, Distribution, RandomKey};
use lfvoid::{Gpu, Tensor};

/// The most dispatches one guided SD-1.5 call may take.
const DISPATCH_BUDGET: u64 = 500;

/// Unit norm scales, zero biases, PyTorch's default elsewhere: finite activations all through.
fn init(name: &str, shape: &[usize]) -> Init {
    match shape.len() {
        1 if name.ends_with("bias") => Init::Constant(0.0),
        1 => Init::Constant(1.0),
        _ => Init::TorchDefault,
    }
}

/// SD-1.5's U-Net config with every width divided by `narrow` (groups and heads kept).
fn narrowed_sd15(narrow: usize) -> UNetConfig {
    let mut config = UNetConfig::sd_v1_5();
    config.block_out_channels = config.block_out_channels.iter().map(|c| c / narrow).collect();
    config.cross_attention_dim /= narrow;
    config
}

/// Dispatches of one batch-2 call at `latent` × `latent` latents, and the kernels behind them.
fn guided_call_dispatches(gpu: &Gpu, config: &UNetConfig, latent: usize) -> (u64, Vec<String>) {
    let mut store = ParamStore::new(gpu, 1, init);
    let unet = UNet2DConditionModel::new(&mut Weights::new(&mut store), config).expect("the U-Net builds");
    let key = |stream| RandomKey { seed: 3, stream };
    let sample = random(gpu, [2, config.in_channels, latent, latent], Distribution::Normal, key(0)).unwrap();
    let context = random(gpu, [2, 77, config.cross_attention_dim], Distribution::Normal, key(1)).unwrap();
    let before = gpu.dispatches_by_kernel();
    let out: Tensor = no_grad(|| unet.forward(&sample, &[501.0], &context, &mut AttentionHook::none())).unwrap();
    let values = out.to_vec_f32().unwrap();
    assert!(values.iter().all(|v| v.is_finite()), "the call's output is finite");
    let count_of = |counts: &[(lfvoid::gpu::Kernel, u64)], kernel| {
        counts.iter().find(|(k, _)| *k == kernel).map_or(0, |(_, n)| *n)
    };
    let after = gpu.dispatches_by_kernel();
    let mut lines = Vec::new();
    let mut total = 0;
    for (kernel, count) in &after {
        let n = count - count_of(&before, *kernel);
        if n > 0 {
            total += n;
            lines.push(format!("{n:5} {}:{}", kernel.shader.file_name(), kernel.entry));
        }
    }
    (total, lines)
}

#[test]
fn sd15_guided_unet_call_fits_the_dispatch_budget() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let (total, lines) = guided_call_dispatches(&gpu, &narrowed_sd15(10), 32);
    println!("SD-1.5 architecture, guided call at 256 px: {total} dispatches\n{}", lines.join("\n"));
    assert!(total <= DISPATCH_BUDGET, "{total} dispatches per guided call, above the budget of {DISPATCH_BUDGET}");
}
