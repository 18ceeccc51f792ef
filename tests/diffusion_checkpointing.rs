//! Gradient checkpointing of the U-Net (tiny-a, trainable): the same gradients as the recorded
//! forward, and far fewer bytes kept for the backward. One test in its own binary, so that the
//! device's live bytes count this forward alone.

mod diffusion_fixture;

use diffusion_fixture::{fixture_dir, gpu, relative_max_error};
use indicatif::ProgressBar;
use lfvoid::diffusion::control::AttentionHook;
use lfvoid::diffusion::pipeline::StableDiffusion;
use lfvoid::diffusion::weights::{load_component, Component};
use lfvoid::jobs::dreambooth::TrainableModels;
use lfvoid::ops::random::{random, Distribution, RandomKey};

/// Recomputing a layer runs the same kernels on the same values, so the parameters' gradients
/// differ only where a tensor's gradient sums its uses in another order: float32 rounding,
/// measured at most 9.8e-7 of a gradient's scale on tiny-a; ten times that is the bar, still far
/// below anything training notices.
const TOLERANCE: f32 = 1e-5;

#[test]
fn checkpointed_u_net_layers_give_the_same_gradients_and_keep_a_fraction() {
    let dir = fixture_dir("tiny-a");
    let sd = StableDiffusion::load(gpu(), &dir, &ProgressBar::hidden()).unwrap();
    let context = sd.encode_prompts(&["a photo of sks cube".into(), "a photo of a cube".into()]).unwrap().hidden_states;
    let sample = random(gpu(), [2, 4, 8, 8], Distribution::Normal, RandomKey { seed: 7, stream: 0 }).unwrap();
    let run = |checkpointing: bool| {
        let weights = load_component(&dir, Component::Unet, &ProgressBar::hidden()).unwrap();
        let mut models = TrainableModels::new(gpu(), weights, &sd.config().unet).unwrap();
        models.set_gradient_checkpointing(checkpointing);
        gpu().synchronize().unwrap();
        let before = gpu().memory().live_bytes;
        let prediction = models.unet().forward(&sample, &[10.0, 700.0], &context, &mut AttentionHook::none()).unwrap();
        let kept = gpu().memory().live_bytes - before;
        let grads = prediction.square().unwrap().sum_all().unwrap().backward().unwrap();
        let values: Vec<(String, Vec<f32>)> = models
            .params()
            .iter()
            .map(|(name, p)| {
                (name.to_string(), grads.get(p).expect("every parameter gets a gradient").to_vec_f32().unwrap())
            })
            .collect();
        (kept, values)
    };
    let (recorded_bytes, recorded) = run(false);
    let (checkpointed_bytes, checkpointed) = run(true);
    println!("kept for the backward: {recorded_bytes} B recorded, {checkpointed_bytes} B checkpointed");
    let mut worst = 0f32;
    for ((name, a), (_, b)) in recorded.iter().zip(&checkpointed) {
        let error = relative_max_error(b, a);
        assert!(error <= TOLERANCE, "d/d{name}: relative max error {error:.3e} under checkpointing");
        worst = worst.max(error);
    }
    println!("gradients of {} parameters: worst relative max error {worst:.3e}", recorded.len());
    // Measured: 244992 B of 2423296 B; what stays is each layer's input and output.
    assert!(checkpointed_bytes * 4 < recorded_bytes, "checkpointing kept {checkpointed_bytes} B of {recorded_bytes} B");
}
