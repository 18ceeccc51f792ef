//! The attention hook: an AttentionStore sees exactly the U-Net's attention sites with the right
//! shapes, materialising the probabilities does not change the result, what a controller
//! hands back is what multiplies V, and heads edited in groups give what one map gives.

mod diffusion_fixture;

use diffusion_fixture::{model, relative_max_error, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::config::UNetConfig;
use lfvoid::diffusion::control::{
    controlled_attention, AttentionControl, AttentionStore, Chain, Location, Place, Site, StoreFilter,
};
use lfvoid::diffusion::pipeline::{SampleRequest, StableDiffusion};
use lfvoid::diffusion::tokenizer::CONTEXT_LENGTH;
use lfvoid::{Result, Tensor};

const CONFIG: &str = "tiny-a";
/// Steps of the runs here: enough to see maps summed over steps, few to keep the test short.
const STEPS: usize = 2;

fn request(golden: &Golden) -> SampleRequest {
    let size = golden.get(&["image_size"]);
    SampleRequest {
        prompts: vec![golden.get(&["pipe", "prompt"]).as_str().unwrap().to_string()],
        negative_prompt: golden.get(&["pipe", "negative_prompt"]).as_str().map(str::to_string),
        steps: STEPS,
        guidance: golden.get(&["pipe", "guidance_scale"]).as_f64().unwrap() as f32,
        size: (size["height"].as_u64().unwrap() as usize, size["width"].as_u64().unwrap() as usize),
        init_latents: Some(golden.tensor("pipe.init_latents")),
        ..SampleRequest::default()
    }
}

/// Every attention site of a U-Net config as (location, resolution, heads), derived from the config.
fn expected_sites(cfg: &UNetConfig, latent: (usize, usize)) -> Vec<(Location, (usize, usize), usize)> {
    let levels = cfg.block_out_channels.len();
    let res = |level: usize| (latent.0 >> level, latent.1 >> level);
    let mut sites = Vec::new();
    for i in (0..levels).filter(|&i| cfg.down_block_types[i].has_attention()) {
        for layer in 0..cfg.layers_per_block {
            sites.push((Location { place: Place::Down, block: i, layer }, res(i), cfg.attention_heads[i]));
        }
    }
    sites.push((Location { place: Place::Mid, block: 0, layer: 0 }, res(levels - 1), cfg.mid_block_heads()));
    for i in (0..levels).filter(|&i| cfg.up_block_types[i].has_attention()) {
        for layer in 0..=cfg.layers_per_block {
            sites.push((Location { place: Place::Up, block: i, layer }, res(levels - 1 - i), cfg.up_block_heads(i)));
        }
    }
    sites
}

fn latent_size(sd: &StableDiffusion, request: &SampleRequest) -> (usize, usize) {
    sd.latent_size(request.size).unwrap()
}

#[test]
fn attention_store_keeps_maps_for_every_site_with_their_shapes() {
    let golden = Golden::read(CONFIG);
    let sd = model(CONFIG);
    let request = request(&golden);
    let mut store = AttentionStore::new(StoreFilter { max_pixels: usize::MAX, ..StoreFilter::default() });
    let sample = sd.sample(&request, Some(&mut store), &ProgressBar::hidden()).unwrap();
    let fused = sd.sample(&request, None, &ProgressBar::hidden()).unwrap();
    assert_eq!(store.steps(), STEPS);

    let latent = latent_size(sd, &request);
    let expected = expected_sites(&sd.config().unet, latent);
    let mut seen = Vec::new();
    for (key, site, maps) in store.maps() {
        let pixels = site.res.0 * site.res.1;
        let keys = if site.cross { CONTEXT_LENGTH } else { pixels };
        assert_eq!(maps.dims(), &[site.heads, pixels, keys], "{key:?}");
        // Each row of a softmax sums to 1; the store holds the sum over STEPS steps.
        let sums = maps.sum(-1, false).unwrap().to_vec_f32().unwrap();
        assert!(sums.iter().all(|s| (s - STEPS as f32).abs() < 1e-4), "{key:?}: row sums {:?}", &sums[..4]);
        seen.push((key.at, key.cross, site.res, site.heads));
    }
    let mut want: Vec<_> =
        expected.iter().flat_map(|&(at, res, heads)| [(at, false, res, heads), (at, true, res, heads)]).collect();
    want.sort();
    seen.sort();
    assert_eq!(seen, want, "sites seen by the store");

    // Materialising every map must not change the result.
    let error = relative_max_error(&sample.latents.to_vec_f32().unwrap(), &fused.latents.to_vec_f32().unwrap());
    assert!(error < 1e-5, "materialised and fused paths differ by {error:e}");
}

#[test]
fn attention_store_filter_keeps_only_small_cross_attention_maps() {
    let golden = Golden::read(CONFIG);
    let sd = model(CONFIG);
    let request = request(&golden);
    let latent = latent_size(sd, &request);
    let smallest = expected_sites(&sd.config().unet, latent).iter().map(|(_, r, _)| r.0 * r.1).min().unwrap();
    let mut store = AttentionStore::new(StoreFilter { cross: true, self_attention: false, max_pixels: smallest });
    sd.sample(&request, Some(&mut store), &ProgressBar::hidden()).unwrap();
    assert!(store.maps().count() > 0, "the smallest sites were kept");
    for (key, site, _) in store.maps() {
        assert!(key.cross && site.res.0 * site.res.1 <= smallest, "{key:?} should have been filtered out");
    }
}

/// Replaces every cross-attention map by uniform weights over the 77 tokens.
struct UniformCrossAttention {
    calls: usize,
}

impl AttentionControl for UniformCrossAttention {
    fn wants(&self, site: &Site) -> bool {
        site.cross
    }

    fn edit(&mut self, _site: &Site, probs: &mut Tensor) -> Result<()> {
        self.calls += 1;
        *probs =
            lfvoid::ops::layout::full(probs.gpu(), probs.shape().clone(), 1.0 / probs.dims()[3] as f32, probs.dtype())?;
        Ok(())
    }

    fn end_step(&mut self, _step: usize, _latents: &mut Tensor) -> Result<()> {
        Ok(())
    }
}

#[test]
fn edited_probabilities_multiply_the_values() {
    let golden = Golden::read(CONFIG);
    let sd = model(CONFIG);
    let request = request(&golden);
    let mut control = UniformCrossAttention { calls: 0 };
    let edited = sd.sample(&request, Some(&mut control), &ProgressBar::hidden()).unwrap();
    let plain = sd.sample(&request, None, &ProgressBar::hidden()).unwrap();
    let latent = latent_size(sd, &request);
    assert_eq!(control.calls, STEPS * expected_sites(&sd.config().unet, latent).len());
    let error = relative_max_error(&edited.latents.to_vec_f32().unwrap(), &plain.latents.to_vec_f32().unwrap());
    assert!(error > 1e-3, "replacing the cross-attention maps changed the latents by only {error:e}");
}

#[test]
fn chained_controllers_see_what_the_previous_ones_left() {
    let golden = Golden::read(CONFIG);
    let sd = model(CONFIG);
    let request = request(&golden);
    let mut uniform = UniformCrossAttention { calls: 0 };
    let mut store =
        AttentionStore::new(StoreFilter { self_attention: false, max_pixels: usize::MAX, ..StoreFilter::default() });
    let mut chain = Chain::new().then(&mut uniform).then(&mut store);
    sd.sample(&request, Some(&mut chain), &ProgressBar::hidden()).unwrap();
    assert_eq!(store.steps(), STEPS);
    assert!(store.maps().count() > 0);
    for (key, _, maps) in store.maps() {
        let uniform_sum = STEPS as f32 / CONTEXT_LENGTH as f32;
        let values = maps.to_vec_f32().unwrap();
        assert!(
            values.iter().all(|v| (v - uniform_sum).abs() < 1e-6),
            "{key:?}: the store saw the maps before the edit"
        );
    }
    assert!(uniform.calls > 0);
}

/// Prompt-to-prompt's self injection on every call (the conditional source row's maps copied to
/// the target rows), which treats every head alike; counts its calls.
struct InjectSelf {
    calls: usize,
}

impl AttentionControl for InjectSelf {
    fn wants(&self, _site: &Site) -> bool {
        true
    }

    fn edit(&mut self, site: &Site, probs: &mut Tensor) -> Result<()> {
        self.calls += 1;
        *probs = lfvoid::ops::attention_edit::inject_self(probs, site.cond_start)?;
        Ok(())
    }

    fn end_step(&mut self, _step: usize, _latents: &mut Tensor) -> Result<()> {
        Ok(())
    }

    fn edits_heads_alike(&self, _site: &Site) -> bool {
        true
    }
}

/// A one-step run's self-attention call in the first layer of `place`'s first block.
fn self_attention_site(place: Place, res: (usize, usize), heads: usize, cond_start: usize) -> Site {
    let at = Location { place, block: 0, layer: 0 };
    Site { step: 0, num_steps: 1, at, cross: false, res, heads, cond_start }
}

/// A map too large for one binding is edited in groups of heads: 5 heads in groups of 2 (three
/// edit calls, the last of one head) give what one map of every head gives, and the edit did
/// change the result. Each head's scores and products are the same arithmetic either way, so
/// the outputs agree to f32 rounding (1e-6 on values of order 1).
#[test]
fn heads_in_groups_give_what_one_map_of_every_head_gives() {
    let gpu = diffusion_fixture::gpu();
    let (batch, lq, lk, heads, head_dim) = (4, 12, 7, 5, 8);
    let random = |rows: usize, salt: u64| {
        let values: Vec<f32> = (0..batch * rows * heads * head_dim)
            .map(|i| lfvoid::reference::random::uniform(i as u32, 0xface, salt) * 2.0 - 1.0)
            .collect();
        Tensor::from_f32(gpu, &values, [batch, rows, heads * head_dim]).unwrap()
    };
    let (q, k, v) = (random(lq, 1), random(lk, 2), random(lk, 3));
    let site = self_attention_site(Place::Up, (3, 4), heads, 2);
    let run = |group: usize| {
        let mut control = InjectSelf { calls: 0 };
        let out = controlled_attention(&mut control, &site, [&q, &k, &v], group).unwrap();
        assert_eq!(out.dims(), &[batch, lq, heads * head_dim]);
        (out.to_vec_f32().unwrap(), control.calls)
    };
    let (whole, one_call) = run(heads);
    let (grouped, calls) = run(2);
    assert_eq!((one_call, calls), (1, 3));
    let error = whole.iter().zip(&grouped).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(error <= 1e-6, "grouped heads differ by {error:e}");
    let plain = lfvoid::diffusion::multi_head::multi_head_attention(&q, &k, &v, heads, false).unwrap();
    let changed = relative_max_error(&whole, &plain.to_vec_f32().unwrap());
    assert!(changed > 1e-2, "the injection changed the output by only {changed:e}");
}

/// A chain splits heads only where every controller that wants the call edits heads alike: an
/// AttentionStore keeps per-head maps, so a chain with one runs whole.
#[test]
fn a_chain_splits_heads_only_if_every_wanting_controller_allows_it() {
    let site = self_attention_site(Place::Down, (4, 4), 8, 1);
    let mut inject = InjectSelf { calls: 0 };
    assert!(Chain::new().then(&mut inject).edits_heads_alike(&site));
    let mut store = AttentionStore::new(StoreFilter { cross: false, self_attention: true, max_pixels: 1024 });
    let mut inject = InjectSelf { calls: 0 };
    assert!(!Chain::new().then(&mut inject).then(&mut store).edits_heads_alike(&site));
    let mut cross_only = AttentionStore::new(StoreFilter { cross: true, self_attention: false, max_pixels: 1024 });
    let mut inject = InjectSelf { calls: 0 };
    assert!(
        Chain::new().then(&mut inject).then(&mut cross_only).edits_heads_alike(&site),
        "the store does not want it"
    );
}
