//! Attention-map editing kernels against their references: CFG batches with one and two targets
//! (and one without guidance), heads 1 and 3, odd query counts, Lk 77 and 13.

use lfvoid::ops::attention_edit::{blend_accumulate, edit_cross, inject_self, local_blend};
use lfvoid::ops::edit_args::{BlendDims, BoxCells, CrossEdit, Directed, ProbsDims};
use lfvoid::reference::attention_edit as reference;

use crate::common::{assert_close, data, forms, tensor, tensor_on};

/// Each replaced entry is a 77-term f32 dot product summed in the same order as the reference;
/// the GPU may contract multiply-adds into fma, a rounding difference of a few ulp per term.
const RTOL: f32 = 2e-6;
const ATOL: f32 = 1e-7;

/// A CFG batch of probabilities: targets = batch - cond_start - 1.
#[derive(Debug, Clone, Copy)]
struct Case {
    batch: usize,
    heads: usize,
    res: (usize, usize),
    lk: usize,
    cond_start: usize,
}

const fn case(batch: usize, heads: usize, res: (usize, usize), lk: usize, cond_start: usize) -> Case {
    Case { batch, heads, res, lk, cond_start }
}

const SHAPES: [Case; 4] =
    [case(4, 1, (3, 5), 77, 2), case(6, 3, (7, 1), 77, 3), case(6, 3, (5, 3), 13, 3), case(2, 1, (1, 9), 13, 0)];

fn dims_of(Case { batch, heads, res, lk, cond_start }: Case) -> ProbsDims {
    ProbsDims { batch, heads, lq: res.0 * res.1, lk, cond_start }
}

fn probabilities(dims: ProbsDims, salt: u64) -> Vec<f32> {
    data(dims.numel(), salt).iter().map(|v| v.abs()).collect()
}

/// Per target: alpha in {0, 0.25, 1}, weights in [0.5, 2.5), strengthened on every third token.
fn token_table(targets: usize, lk: usize) -> Vec<f32> {
    let noise = data(targets * lk, 7);
    let mut table = Vec::new();
    for t in 0..targets {
        table.extend((0..lk).map(|n| [1.0, 0.0, 0.25][(n + t) % 3]));
        table.extend((0..lk).map(|n| 1.5 + noise[t * lk + n]));
        table.extend((0..lk).map(|n| if n % 3 == 0 { 1.0 } else { 0.0 }));
    }
    table
}

#[test]
fn cross_replacement_with_weights_matches_the_reference() {
    for shape @ Case { batch, heads, lk, cond_start, .. } in SHAPES {
        let dims = dims_of(shape);
        let probs = probabilities(dims, 1);
        let mapper: Vec<f32> = data(dims.targets() * lk * lk, 2).iter().map(|v| v.max(0.0)).collect();
        let tokens = token_table(dims.targets(), lk);
        let want = reference::edit_cross(
            &probs,
            dims,
            &CrossEdit { mapper: Some(&mapper[..]), tokens: &tokens[..], directed: None },
        );
        let (mt, tt) = (tensor(&mapper, &[dims.targets(), lk, lk]), tensor(&tokens, &[dims.targets(), 3, lk]));
        let probs_t = tensor(&probs, &[batch, heads, dims.lq, lk]);
        let got = edit_cross(&probs_t, cond_start, &CrossEdit { mapper: Some(&mt), tokens: &tt, directed: None })
            .unwrap()
            .to_vec_f32()
            .unwrap();
        assert_close(&format!("cross {dims:?}"), &got, &want, RTOL, ATOL);
        assert_eq!(got[..(cond_start + 1) * heads * dims.lq * lk], probs[..(cond_start + 1) * heads * dims.lq * lk]);
    }
}

#[test]
fn directed_diffusion_on_own_and_mapped_maps_matches_the_reference() {
    let boxes = [
        BoxCells { top: 1, left: 0, height: 2, width: 1 },
        BoxCells { top: 0, left: 1, height: 1, width: 2 },
        BoxCells { top: 0, left: 0, height: 0, width: 0 },
    ];
    for (shape @ Case { batch, heads, res, lk, cond_start }, cells) in SHAPES.into_iter().zip(boxes.iter().cycle()) {
        let dims = dims_of(shape);
        let cells = BoxCells { height: cells.height.min(res.0), width: cells.width.min(res.1), ..*cells };
        let probs = probabilities(dims, 3);
        let mapper: Vec<f32> = data(dims.targets() * lk * lk, 4).iter().map(|v| v.max(0.0)).collect();
        let tokens = token_table(dims.targets(), lk);
        let gauss: Vec<f32> = data((cells.height * cells.width).max(1), 5).iter().map(|v| v.abs()).collect();
        let (mt, tt, gt) = (
            tensor(&mapper, &[dims.targets(), lk, lk]),
            tensor(&tokens, &[dims.targets(), 3, lk]),
            tensor(&gauss, &[gauss.len()]),
        );
        let probs_t = tensor(&probs, &[batch, heads, dims.lq, lk]);
        for (mapped, weaken) in [(false, 0.01), (true, 1.0)] {
            let directed = Directed { map_width: res.1, cells, gauss: &gauss[..], strength: 3.5, weaken };
            let want = reference::edit_cross(
                &probs,
                dims,
                &CrossEdit { mapper: mapped.then_some(&mapper[..]), tokens: &tokens[..], directed: Some(directed) },
            );
            let edit = CrossEdit {
                mapper: mapped.then_some(&mt),
                tokens: &tt,
                directed: Some(Directed { map_width: res.1, cells, gauss: &gt, strength: 3.5, weaken }),
            };
            let got = edit_cross(&probs_t, cond_start, &edit).unwrap().to_vec_f32().unwrap();
            assert_close(&format!("directed {dims:?} {cells:?} mapped {mapped}"), &got, &want, RTOL, ATOL);
        }
    }
}

#[test]
fn self_injection_copies_the_source_row_exactly() {
    for shape @ Case { batch, heads, res, cond_start, .. } in SHAPES {
        let lq = res.0 * res.1;
        let dims = dims_of(Case { lk: lq, ..shape });
        let probs = probabilities(dims, 6);
        let got = inject_self(&tensor(&probs, &[batch, heads, lq, lq]), cond_start).unwrap().to_vec_f32().unwrap();
        assert_eq!(got, reference::inject_self(&probs, dims), "{dims:?}");
        assert_ne!(got, probs, "{dims:?}: the targets changed");
    }
}

#[test]
fn blend_sums_accumulate_like_the_reference() {
    for shape @ Case { batch, heads, lk, cond_start, .. } in SHAPES {
        let dims = dims_of(shape);
        let prompts = batch - cond_start;
        let weights: Vec<f32> = (0..prompts * lk).map(|i| (i % 5 == 1) as u8 as f32).collect();
        let wt = tensor(&weights, &[prompts, lk]);
        let (mut want, mut got) =
            (vec![0.0; prompts * dims.lq], tensor(&vec![0.0; prompts * dims.lq], &[prompts, dims.lq]));
        for salt in [8, 9] {
            let probs = probabilities(dims, salt);
            want = reference::blend_accumulate(&want, &probs, dims, &weights);
            got = blend_accumulate(&got, &tensor(&probs, &[batch, heads, dims.lq, lk]), cond_start, &wt).unwrap();
        }
        // Sums of 2·H·Lk products in the reference's order, fma contraction allowed.
        assert_close(&format!("blend sums {dims:?}"), &got.to_vec_f32().unwrap(), &want, RTOL, ATOL);
    }
}

#[test]
fn local_blend_matches_the_reference() {
    // Low maps with a few peaks keep every pooled / max ratio far from the 0.3 threshold, so the
    // kernel's division (2.5 ulp in WGSL) cannot flip a mask cell, and leave part of the mask empty.
    for (prompts, channels, latent, map) in [(2, 4, (16, 20), (4, 5)), (3, 1, (7, 5), (1, 1)), (3, 2, (24, 24), (6, 6))]
    {
        let dims = BlendDims { prompts, channels, latent, map };
        let cells = map.0 * map.1;
        let sums: Vec<f32> =
            (0..prompts * cells).map(|i| if (i % cells + 7 * (i / cells)) % 11 == 0 { 1.0 } else { 0.05 }).collect();
        let latents = data(prompts * channels * latent.0 * latent.1, 11);
        let (want, masks) = reference::local_blend(&latents, &sums, dims, 0.3);
        // Both forms: the tiled one takes the maxima with subgroup operations where it can.
        for gpu in forms() {
            let got = local_blend(
                &tensor_on(&gpu, &latents, &[prompts, channels, latent.0, latent.1]),
                &tensor_on(&gpu, &sums, &[prompts, map.0 * map.1]),
                map,
                0.3,
            )
            .unwrap()
            .to_vec_f32()
            .unwrap();
            assert_eq!(got, want, "{dims:?} ({})", gpu.kernel_form().name());
        }
        assert!(masks.contains(&1.0), "{dims:?}: some cells take the target");
        assert!(masks.contains(&0.0) || map == (1, 1), "{dims:?}: some cells keep the source");
    }
}
