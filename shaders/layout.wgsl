// Layout kernels: one strided copy that expresses permute, slice, concat and broadcast, and a fill.
// Elements are copied as whole `WORD`s (32-bit words at f32 precision, which serve every 4-byte
// element type; f16 at f16 precision).

const MAX_RANK: u32 = 8u;
const WG: u32 = 256u;

// `strided_copy`: element i of the dims-shaped region goes from src_offset + coords . src_strides
// to dst_offset + coords . dst_strides (the first rank entries of each array are used).
struct CopyParams {
    count: u32,
    rank: u32,
    src_offset: u32,
    dst_offset: u32,
    dims: array<u32, MAX_RANK>,
    src_strides: array<u32, MAX_RANK>,
    dst_strides: array<u32, MAX_RANK>,
}

// `fill`: bits is the element's bit pattern (an f16's in the low 16 bits).
struct FillParams {
    count: u32,
    bits: u32,
}

// `unpack_u8`: src holds ceil(count / 4) words.
struct UnpackParams {
    count: u32,
}

@group(0) @binding(0) var<storage, read> region: CopyParams;
@group(0) @binding(0) var<storage, read> splat: FillParams;
@group(0) @binding(0) var<storage, read> unpack: UnpackParams;
@group(0) @binding(1) var<storage, read_write> dst: array<WORD>;
@group(0) @binding(2) var<storage, read> src: array<WORD>;
@group(0) @binding(1) var<storage, read_write> pixels: array<ET>;
@group(0) @binding(2) var<storage, read> packed: array<u32>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

@compute @workgroup_size(256)
fn strided_copy(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= region.count) { return; }
    let rank = region.rank;
    var rest = i;
    var src_at = region.src_offset;
    var dst_at = region.dst_offset;
    for (var d = 0u; d < rank; d++) {
        let axis = rank - 1u - d;
        let dim = region.dims[axis];
        let coord = rest % dim;
        rest = rest / dim;
        src_at += coord * region.src_strides[axis];
        dst_at += coord * region.dst_strides[axis];
    }
    dst[dst_at] = src[src_at];
}

@compute @workgroup_size(256)
fn fill(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= splat.count) { return; }
    dst[i] = word(splat.bits);
}

// Bytes packed four to a word (little-endian: byte i is bits 8 (i % 4) of word i / 4) widened to
// floats, so u8 pixels cross to the GPU at a quarter of the size of host floats.
@compute @workgroup_size(256)
fn unpack_u8(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= unpack.count) { return; }
    let byte = (packed[i / 4u] >> (8u * (i % 4u))) & 0xffu;
    pixels[i] = ET(f32(byte));
}
