// Attention editing (prompt-to-prompt, Directed Diffusion, LocalBlend) on a CFG batch of
// probabilities [B, H, Lq, Lk]: rows up to and including `cond_start` (the unconditional half and
// the conditional source) pass through; each target row cond_start + 1 + t is rewritten from itself
// and the source row. One element per thread except `local_blend` (one workgroup per prompt).
// `workgroup.wgsl` or `subgroup.wgsl` is prepended (WG, Threads, workgroup_max).

@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
// The probabilities [B, H, Lq, Lk].
@group(0) @binding(2) var<storage, read> probs: array<ET>;
// [T, Lk, Lk]: target token n of target t reads Σ_w source[w] · mapper[t, w, n].
@group(0) @binding(3) var<storage, read> mapper: array<ET>;
// edit_cross: [T, 3, Lk] (alpha, weight, strengthened); blend_accumulate: [P, Lk] token weights.
@group(0) @binding(4) var<storage, read> tokens: array<ET>;
// Directed Diffusion's Gaussian over the box's cells, row-major.
@group(0) @binding(5) var<storage, read> gauss: array<ET>;
// LocalBlend's running sums [P, h, w].
@group(0) @binding(6) var<storage, read> sums: array<ET>;
// Latents [P, C, H, W].
@group(0) @binding(7) var<storage, read> latents: array<ET>;

// The probabilities' dims [B, H, Lq, Lk] and the source row (`blend_accumulate` reads just these).
struct Probs {
    batch: u32,
    heads: u32,
    lq: u32,
    lk: u32,
    cond_start: u32,
}

// `edit_cross`: mix and directed are 1 where the edit has a mapper or a Directed Diffusion box
// (rows of map_width cells; the box's top, left, height, width in cells), else 0.
struct CrossParams {
    probs: Probs,
    mix: u32,
    directed: u32,
    map_width: u32,
    top: u32,
    left: u32,
    height: u32,
    width: u32,
    strength: f32,
    weaken: f32,
}

// `inject_self`: plane = H·Lq·Lk, the elements of one batch row.
struct InjectParams {
    batch: u32,
    plane: u32,
    cond_start: u32,
}

// `local_blend`: latents [prompts, channels, height, width], maps [prompts, map_height, map_width].
struct LocalBlendParams {
    prompts: u32,
    channels: u32,
    height: u32,
    width: u32,
    map_height: u32,
    map_width: u32,
    threshold: f32,
}

@group(0) @binding(0) var<storage, read> edit: CrossParams;
@group(0) @binding(0) var<storage, read> inject: InjectParams;
@group(0) @binding(0) var<storage, read> blend_dims: Probs;
@group(0) @binding(0) var<storage, read> blend: LocalBlendParams;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

// v = own; if mix: v = alpha · mapped + (1 − alpha) · v; v *= weight; if directed: inside the box
// for strengthened tokens v = v · strength + G, else v = v · weaken.
@compute @workgroup_size(256)
fn edit_cross(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
              @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let dims = edit.probs;
    let heads = dims.heads;
    let lq = dims.lq;
    let lk = dims.lk;
    let cond_start = dims.cond_start;
    if (i >= dims.batch * heads * lq * lk) { return; }
    let n = i % lk;
    let q = (i / lk) % lq;
    let h = (i / (lk * lq)) % heads;
    let b = i / (lk * lq * heads);
    if (b <= cond_start) {
        dst[i] = ET(f32(probs[i]));
        return;
    }
    let t = b - cond_start - 1u;
    let token = t * 3u * lk + n;
    var v = f32(probs[i]);
    if (edit.mix != 0u) {
        let source = ((cond_start * heads + h) * lq + q) * lk;
        var mapped = 0.0;
        for (var w = 0u; w < lk; w++) {
            mapped += f32(probs[source + w]) * f32(mapper[(t * lk + w) * lk + n]);
        }
        let alpha = f32(tokens[token]);
        v = alpha * mapped + (1.0 - alpha) * v;
    }
    v = v * f32(tokens[token + lk]);
    if (edit.directed != 0u) {
        let y = q / edit.map_width;
        let x = q % edit.map_width;
        let top = edit.top;
        let left = edit.left;
        let inside = y >= top && y < top + edit.height && x >= left && x < left + edit.width;
        if (inside && f32(tokens[token + 2u * lk]) != 0.0) {
            v = v * edit.strength + f32(gauss[(y - top) * edit.width + (x - left)]);
        } else {
            v = v * edit.weaken;
        }
    }
    dst[i] = ET(v);
}

// Every target row becomes a copy of the source row.
@compute @workgroup_size(256)
fn inject_self(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let plane = inject.plane;
    let cond_start = inject.cond_start;
    if (i >= inject.batch * plane) { return; }
    let b = i / plane;
    dst[i] = ET(select(f32(probs[i]), f32(probs[cond_start * plane + i % plane]), b > cond_start));
}

// dst [P, Lq] (P = B − cond_start) =
// sums + Σ_h Σ_n tokens[p, n] · probs[cond_start + p, h, q, n].
@compute @workgroup_size(256)
fn blend_accumulate(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                    @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let dims = blend_dims;
    let lq = dims.lq;
    let lk = dims.lk;
    if (i >= (dims.batch - dims.cond_start) * lq) { return; }
    let q = i % lq;
    let p = i / lq;
    var acc = f32(sums[i]);
    for (var h = 0u; h < dims.heads; h++) {
        let start = (((dims.cond_start + p) * dims.heads + h) * lq + q) * lk;
        for (var n = 0u; n < lk; n++) {
            acc += f32(probs[start + n]) * f32(tokens[p * lk + n]);
        }
    }
    dst[i] = ET(acc);
}

// The 3x3 max-pooled map of prompt p at the map cell nearest to latent cell `cell`.
fn pooled_at(p: u32, cell: u32) -> f32 {
    let map_h = blend.map_height;
    let map_w = blend.map_width;
    let sy = (cell / blend.width) * map_h / blend.height;
    let sx = (cell % blend.width) * map_w / blend.width;
    var best = bitcast<f32>(0xff800000u);
    for (var yy = max(sy, 1u) - 1u; yy < min(sy + 2u, map_h); yy++) {
        for (var xx = max(sx, 1u) - 1u; xx < min(sx + 2u, map_w); xx++) {
            best = max(best, f32(sums[(p * map_h + yy) * map_w + xx]));
        }
    }
    return best;
}

// One workgroup per prompt p. Mask of a prompt:
// pooled / max(pooled) > threshold on the latent grid (empty where the maximum is 0); prompt p's latents become
// x_src + (mask_src ∪ mask_p) · (x_p − x_src) (the source's stay as they are).
@compute @workgroup_size(256)
fn local_blend(@builtin(workgroup_id) wid: vec3<u32>, threads: Threads) {
    let lid = threads.index;
    let p = wid.x;
    let cells = blend.height * blend.width;
    let plane = blend.channels * cells;
    let threshold = blend.threshold;
    var source_max = bitcast<f32>(0xff800000u);
    var own_max = source_max;
    for (var c = lid; c < cells; c += WG) {
        source_max = max(source_max, pooled_at(0u, c));
        own_max = max(own_max, pooled_at(p, c));
    }
    source_max = workgroup_max(threads, source_max);
    own_max = workgroup_max(threads, own_max);
    for (var i = lid; i < plane; i += WG) {
        let cell = i % cells;
        let inside = (source_max > 0.0 && pooled_at(0u, cell) / source_max > threshold)
            || (own_max > 0.0 && pooled_at(p, cell) / own_max > threshold);
        let src = f32(latents[i]);
        dst[p * plane + i] = ET(src + select(0.0, 1.0, inside) * (f32(latents[p * plane + i]) - src));
    }
}
