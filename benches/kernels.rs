//! Kernel throughput in GFLOP/s at Stable Diffusion and DrQ-v2 shapes, each next to a CPU
//! baseline of the same op measured in the same run (the `gemm` crate: matmul directly, conv as
//! im2col + gemm, attention as gemm + softmax + gemm). Every op runs in both kernel forms:
//! `lfvoid` is the adapter's default form (portable on a CPU adapter, tiled elsewhere), the other
//! form is `lfvoid-portable` or `lfvoid-tiled`; matmul also runs on f16 tensors (`lfvoid-f16`,
//! the default form) where the adapter has SHADER_F16, and on the tensor cores (`lfvoid-coopmat-f16`)
//! when run under `LFVOID_KERNELS=coopmat`. Criterion reports elements/s with one
//! element per FLOP; a summary table with the forms, f16 and their ratios is printed at the end.
//! The row reductions (softmax, GroupNorm + SiLU) count one element per input value instead and
//! stand next to lfvoid's single-threaded CPU reference; their tiled form reduces in subgroups
//! where the adapter has them.
//!
//! `cargo bench --bench kernels` (add `-- matmul` etc. to filter). On the software adapter each
//! large case takes seconds per iteration, so samples are few.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use lfvoid::gpu::KernelForm;
use lfvoid::ops::attention::{attention_fused, AttentionInput, HeadLayout, Heads};
use lfvoid::ops::conv::{conv2d, Conv2dOptions, Epilogue};
use lfvoid::ops::matmul::{matmul_with, MatmulOptions};
use lfvoid::ops::norm::group_norm_activated;
use lfvoid::ops::softmax::softmax;
use lfvoid::ops::Activation;
use lfvoid::reference::attention::HeadDims;
use lfvoid::{DType, Gpu, Tensor};

const FORMS: [KernelForm; 2] = [KernelForm::Portable, KernelForm::Tiled];

/// The criterion function name of the f16 runs (the adapter's default form).
const HALF: &str = "lfvoid-f16";

/// The criterion function name of the f16 matmul under `LFVOID_KERNELS=coopmat` (the tensor cores).
const COOPMAT_HALF: &str = "lfvoid-coopmat-f16";

/// The function name of this context's f16 runs.
fn half_id(gpu: &Gpu) -> &'static str {
    if gpu.kernel_form() == KernelForm::Coopmat {
        COOPMAT_HALF
    } else {
        HALF
    }
}

/// The criterion function name of a kernel form: `lfvoid` for the adapter's default form, as
/// before there were two.
fn form_id(gpu: &Gpu, form: KernelForm) -> String {
    if form == gpu.kernel_form() {
        "lfvoid".into()
    } else {
        format!("lfvoid-{}", form.name())
    }
}

fn values(n: usize) -> Vec<f32> {
    (0..n).map(|i| ((i * 7919 % 1000) as f32 / 500.0) - 1.0).collect()
}

/// C[m, n] = A[m, k] @ B[k, n] on all cores, row-major.
fn cpu_matmul(a: &[f32], b: &[f32], c: &mut [f32], m: usize, n: usize, k: usize) {
    cpu_matmul_strided(a, [1, k as isize], b, c, m, n, k);
}

/// [`cpu_matmul`] with A read through its (column, row) strides: [1, k] for A stored [m, k],
/// [m, 1] for A stored transposed as [k, m].
fn cpu_matmul_strided(a: &[f32], a_strides: [isize; 2], b: &[f32], c: &mut [f32], m: usize, n: usize, k: usize) {
    // SAFETY: the slices hold m*k, k*n and m*n elements laid out as the strides say.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            a_strides[0],
            a_strides[1],
            b.as_ptr(),
            1,
            n as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::Rayon(0),
        );
    }
}

struct ConvCase {
    name: &'static str,
    batch: usize,
    cin: usize,
    cout: usize,
    size: usize,
    stride: usize,
    padding: usize,
}

impl ConvCase {
    fn out_size(&self) -> usize {
        (self.size + 2 * self.padding - 3) / self.stride + 1
    }

    fn flops(&self) -> u64 {
        (2 * self.batch * self.cout * self.cin * 9 * self.out_size() * self.out_size()) as u64
    }

    /// im2col of one sample into [cin*9, out*out].
    fn im2col(&self, x: &[f32], columns: &mut [f32]) {
        let (s, o) = (self.size, self.out_size());
        for c in 0..self.cin {
            for ky in 0..3 {
                for kx in 0..3 {
                    let row = (c * 9 + ky * 3 + kx) * o * o;
                    for oy in 0..o {
                        for ox in 0..o {
                            let iy = (oy * self.stride + ky) as isize - self.padding as isize;
                            let ix = (ox * self.stride + kx) as isize - self.padding as isize;
                            let inside = iy >= 0 && ix >= 0 && (iy as usize) < s && (ix as usize) < s;
                            columns[row + oy * o + ox] =
                                if inside { x[(c * s + iy as usize) * s + ix as usize] } else { 0.0 };
                        }
                    }
                }
            }
        }
    }
}

const CONV_CASES: [ConvCase; 5] = [
    ConvCase { name: "sd 320ch 64x64", batch: 1, cin: 320, cout: 320, size: 64, stride: 1, padding: 1 },
    ConvCase { name: "sd 640ch 32x32", batch: 1, cin: 640, cout: 640, size: 32, stride: 1, padding: 1 },
    ConvCase { name: "sd 1280ch 16x16", batch: 1, cin: 1280, cout: 1280, size: 16, stride: 1, padding: 1 },
    ConvCase { name: "drq 9->32 s2 84x84 b256", batch: 256, cin: 9, cout: 32, size: 84, stride: 2, padding: 0 },
    ConvCase { name: "drq 32->32 41x41 b256", batch: 256, cin: 32, cout: 32, size: 41, stride: 1, padding: 0 },
];

/// One matmul case: C[m, n] = A[m, k] @ B[k, n], with A stored transposed ([k, m]) where
/// `transpose_a`, as a weight gradient xᵀ·dy reads its input.
struct MatmulCase {
    name: &'static str,
    m: usize,
    n: usize,
    k: usize,
    transpose_a: bool,
}

const fn case(name: &'static str, m: usize, n: usize, k: usize, transpose_a: bool) -> MatmulCase {
    MatmulCase { name, m, n, k, transpose_a }
}

/// SD's projections, and one head of the discriminator's first layer at 84x84 (a column chunk of
/// the 39200 features, 256 mixed rows, 1024 hidden): its forward and its weight gradient.
const MATMUL_CASES: [MatmulCase; 6] = [
    case("1024^3", 1024, 1024, 1024, false),
    case("4096x320x320", 4096, 320, 320, false),
    case("4096x320x1280", 4096, 1280, 320, false),
    case("1024x640x640", 1024, 640, 640, false),
    case("drq head 256x1024x3268", 256, 1024, 3268, false),
    case("drq grad At 3268x1024x256", 3268, 1024, 256, true),
];

fn bench_matmul(c: &mut Criterion, gpu: &Gpu) {
    let mut group = c.benchmark_group("matmul");
    group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
    for &MatmulCase { name, m, n, k, transpose_a } in &MATMUL_CASES {
        group.throughput(Throughput::Elements((2 * m * n * k) as u64));
        let (a, b) = (values(m * k), values(k * n));
        let a_dims = if transpose_a { [k, m] } else { [m, k] };
        let options = MatmulOptions { transpose_a, ..Default::default() };
        for form in FORMS {
            let on = gpu.with_kernel_form(form);
            let (ta, tb) = (Tensor::from_f32(&on, &a, a_dims).unwrap(), Tensor::from_f32(&on, &b, [k, n]).unwrap());
            group.bench_function(BenchmarkId::new(form_id(gpu, form), name), |bench| {
                bench.iter(|| {
                    let out = matmul_with(&ta, &tb, &options).unwrap();
                    gpu.synchronize().unwrap();
                    out
                })
            });
        }
        if gpu.features().contains(wgpu::Features::SHADER_F16) {
            let half = |x: &[f32], dims: [usize; 2]| Tensor::from_f32_as(gpu, x, dims, DType::F16).unwrap();
            let (ta, tb) = (half(&a, a_dims), half(&b, [k, n]));
            group.bench_function(BenchmarkId::new(half_id(gpu), name), |bench| {
                bench.iter(|| {
                    let out = matmul_with(&ta, &tb, &options).unwrap();
                    gpu.synchronize().unwrap();
                    out
                })
            });
        }
        let mut out = vec![0.0; m * n];
        let a_strides = if transpose_a { [m as isize, 1] } else { [1, k as isize] };
        group.bench_function(BenchmarkId::new("cpu-gemm", name), |bench| {
            bench.iter(|| cpu_matmul_strided(&a, a_strides, &b, &mut out, m, n, k))
        });
    }
    group.finish();
}

fn bench_conv(c: &mut Criterion, gpu: &Gpu) {
    let mut group = c.benchmark_group("conv3x3");
    group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
    for case in &CONV_CASES {
        group.throughput(Throughput::Elements(case.flops()));
        let x = values(case.batch * case.cin * case.size * case.size);
        let w = values(case.cout * case.cin * 9);
        let options = Conv2dOptions {
            stride: (case.stride, case.stride),
            padding: (case.padding, case.padding),
            ..Default::default()
        };
        for form in FORMS {
            let on = gpu.with_kernel_form(form);
            let xt = Tensor::from_f32(&on, &x, [case.batch, case.cin, case.size, case.size]).unwrap();
            let wt = Tensor::from_f32(&on, &w, [case.cout, case.cin, 3, 3]).unwrap();
            group.bench_function(BenchmarkId::new(form_id(gpu, form), case.name), |bench| {
                bench.iter(|| {
                    let out = conv2d(&xt, &wt, &options, &Epilogue::default()).unwrap();
                    gpu.synchronize().unwrap();
                    out
                })
            });
        }
        let o = case.out_size();
        let mut columns = vec![0.0; case.cin * 9 * o * o];
        let mut out = vec![0.0; case.cout * o * o];
        let sample = case.cin * case.size * case.size;
        group.bench_function(BenchmarkId::new("cpu-im2col-gemm", case.name), |bench| {
            bench.iter(|| {
                for b in 0..case.batch {
                    case.im2col(&x[b * sample..(b + 1) * sample], &mut columns);
                    cpu_matmul(&w, &columns, &mut out, case.cout, o * o, case.cin * 9);
                }
            })
        });
    }
    group.finish();
}

fn cpu_attention(q: &[f32], k: &[f32], v: &[f32], out: &mut [f32], scores: &mut [f32], dims: HeadDims) {
    let HeadDims { bh: heads, lq, lk, d } = dims;
    let scale = 1.0 / (d as f32).sqrt();
    for h in 0..heads {
        let (qh, kh, vh) =
            (&q[h * lq * d..(h + 1) * lq * d], &k[h * lk * d..(h + 1) * lk * d], &v[h * lk * d..(h + 1) * lk * d]);
        // SAFETY: q is [lq, d], k is [lk, d] read transposed as [d, lk], scores is [lq, lk].
        unsafe {
            gemm::gemm(
                lq,
                lk,
                d,
                scores.as_mut_ptr(),
                1,
                lk as isize,
                false,
                qh.as_ptr(),
                1,
                d as isize,
                kh.as_ptr(),
                d as isize,
                1,
                0.0,
                scale,
                false,
                false,
                false,
                gemm::Parallelism::Rayon(0),
            );
        }
        for row in scores.chunks_mut(lk) {
            let max = row.iter().cloned().fold(f32::MIN, f32::max);
            let mut sum = 0.0;
            for s in row.iter_mut() {
                *s = (*s - max).exp();
                sum += *s;
            }
            row.iter_mut().for_each(|s| *s /= sum);
        }
        cpu_matmul(scores, vh, &mut out[h * lq * d..(h + 1) * lq * d], lq, d, lk);
    }
}

fn bench_attention(c: &mut Criterion, gpu: &Gpu) {
    let mut group = c.benchmark_group("attention");
    group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
    for (name, heads, lq, lk, d) in [("self 8h 4096 d40", 8, 4096, 4096, 40), ("cross 8h 4096x77 d40", 8, 4096, 77, 40)]
    {
        group.throughput(Throughput::Elements((4 * heads * lq * lk * d) as u64));
        let (q, k, v) = (values(heads * lq * d), values(heads * lk * d), values(heads * lk * d));
        for form in FORMS {
            let on = gpu.with_kernel_form(form);
            let (qt, kt, vt) = (
                Tensor::from_f32(&on, &q, [1, heads, lq, d]).unwrap(),
                Tensor::from_f32(&on, &k, [1, heads, lk, d]).unwrap(),
                Tensor::from_f32(&on, &v, [1, heads, lk, d]).unwrap(),
            );
            let input = AttentionInput {
                batch: 1,
                heads,
                head_dim: d,
                query: Heads { tensor: &qt, layout: HeadLayout::bhld(heads, lq, d), len: lq },
                key: Heads { tensor: &kt, layout: HeadLayout::bhld(heads, lk, d), len: lk },
                value: Heads { tensor: &vt, layout: HeadLayout::bhld(heads, lk, d), len: lk },
                scale: 1.0 / (d as f32).sqrt(),
                mask: None,
                causal: false,
            };
            group.bench_function(BenchmarkId::new(form_id(gpu, form), name), |bench| {
                bench.iter(|| {
                    let out = attention_fused(&input).unwrap();
                    gpu.synchronize().unwrap();
                    out
                })
            });
        }
        let mut out = vec![0.0; heads * lq * d];
        let mut scores = vec![0.0; lq * lk];
        group.bench_function(BenchmarkId::new("cpu-gemm", name), |bench| {
            bench.iter(|| cpu_attention(&q, &k, &v, &mut out, &mut scores, HeadDims { bh: heads, lq, lk, d }))
        });
    }
    group.finish();
}

/// The reduction cases: softmax rows (8 heads x 4096 queries of a cross-attention map over 77
/// tokens, as prompt-to-prompt edits them; a self-attention map's 4096-wide rows) and GroupNorm +
/// SiLU at the U-Net's 64 x 64 level (32 groups of 10 channels).
enum ReductionCase {
    Softmax { rows: usize, len: usize },
    GroupNormSilu { dims: [usize; 4], groups: usize },
}

const REDUCTION_CASES: [(&str, ReductionCase); 3] = [
    ("softmax 32768x77", ReductionCase::Softmax { rows: 8 * 4096, len: 77 }),
    ("softmax 1024x4096", ReductionCase::Softmax { rows: 1024, len: 4096 }),
    ("groupnorm+silu 2x320x64x64", ReductionCase::GroupNormSilu { dims: [2, 320, 64, 64], groups: 32 }),
];

impl ReductionCase {
    fn elements(&self) -> usize {
        match self {
            Self::Softmax { rows, len } => rows * len,
            Self::GroupNormSilu { dims, .. } => dims.iter().product(),
        }
    }

    fn run(&self, gpu: &Gpu, x: &Tensor) -> Tensor {
        let out = match *self {
            Self::Softmax { .. } => softmax(x).unwrap(),
            Self::GroupNormSilu { groups, .. } => {
                group_norm_activated(x, groups, 1e-5, None, Activation::Silu).unwrap()
            }
        };
        gpu.synchronize().unwrap();
        out
    }

    fn run_cpu(&self, x: &[f32]) -> Vec<f32> {
        match *self {
            Self::Softmax { len, .. } => lfvoid::reference::reduce::softmax(x, len, false),
            Self::GroupNormSilu { dims, groups } => {
                let spatial = dims[2] * dims[3];
                let normed =
                    lfvoid::reference::norm::normalize_groups(x, dims[1] / groups, spatial, groups, 1e-5, None);
                normed.into_iter().map(|v| lfvoid::reference::elementwise::activate(Activation::Silu, v)).collect()
            }
        }
    }

    fn dims(&self) -> Vec<usize> {
        match *self {
            Self::Softmax { rows, len } => vec![rows, len],
            Self::GroupNormSilu { dims, .. } => dims.to_vec(),
        }
    }
}

fn bench_reductions(c: &mut Criterion, gpu: &Gpu) {
    let mut group = c.benchmark_group("reductions");
    group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
    for (name, case) in &REDUCTION_CASES {
        group.throughput(Throughput::Elements(case.elements() as u64));
        let x = values(case.elements());
        for form in FORMS {
            let on = gpu.with_kernel_form(form);
            let xt = Tensor::from_f32(&on, &x, case.dims()).unwrap();
            group.bench_function(BenchmarkId::new(form_id(gpu, form), name), |bench| bench.iter(|| case.run(gpu, &xt)));
        }
        group.bench_function(BenchmarkId::new("cpu-reference", name), |bench| bench.iter(|| case.run_cpu(&x)));
    }
    group.finish();
}

/// Mean time per iteration criterion recorded for `group/function/case`, in seconds.
fn recorded_seconds(group: &str, function: &str, case: &str) -> Option<f64> {
    let dir = std::env::var("CARGO_TARGET_DIR").unwrap_or_else(|_| "target".into());
    let case = case.replace(['^', '/', '>'], "_");
    let path = format!("{dir}/criterion/{group}/{function}/{case}/new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let json: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(json["mean"]["point_estimate"].as_f64()? * 1e-9)
}

fn summary(_: &mut Criterion) {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let mut rows: Vec<(String, String, String, u64)> = Vec::new();
    for MatmulCase { name, m, n, k, .. } in &MATMUL_CASES {
        rows.push(("matmul".into(), "cpu-gemm".into(), (*name).into(), (2 * m * n * k) as u64));
    }
    for case in &CONV_CASES {
        rows.push(("conv3x3".into(), "cpu-im2col-gemm".into(), case.name.into(), case.flops()));
    }
    for (name, heads, lq, lk, d) in
        [("self 8h 4096 d40", 8usize, 4096usize, 4096usize, 40usize), ("cross 8h 4096x77 d40", 8, 4096, 77, 40)]
    {
        rows.push(("attention".into(), "cpu-gemm".into(), name.into(), (4 * heads * lq * lk * d) as u64));
    }
    for (name, case) in &REDUCTION_CASES {
        rows.push(("reductions".into(), "cpu-reference".into(), (*name).into(), case.elements() as u64));
    }
    println!(
        "\nGFLOP/s (reductions: G elements/s); ratio = lfvoid / CPU; default kernel form: {}",
        gpu.kernel_form().name()
    );
    println!(
        "{:<10} {:<28} {:>10} {:>10} {:>10} {:>10} {:>14} {:>11} {:>9} {:>13}",
        "op", "case", "portable", "tiled", "f16", "CPU", "ratio portable", "ratio tiled", "ratio f16", "ratio coopmat"
    );
    // Small rates keep three significant digits.
    let cell = |value: Option<f64>, precision: usize, width: usize| match value {
        Some(v) if v < 0.1 => format!("{v:>width$.4}"),
        Some(v) => format!("{v:>width$.precision$}"),
        None => format!("{:>width$}", "-"),
    };
    for (group, baseline, case, flops) in rows {
        let Some(theirs) = recorded_seconds(&group, &baseline, &case) else {
            continue;
        };
        let g_theirs = flops as f64 / theirs * 1e-9;
        let gflops = |function: &str| recorded_seconds(&group, function, &case).map(|s| flops as f64 / s * 1e-9);
        let ours = FORMS.map(|form| gflops(&form_id(&gpu, form)));
        let half = gflops(HALF);
        let coopmat = gflops(COOPMAT_HALF);
        if ours.iter().all(Option::is_none) {
            continue;
        }
        println!(
            "{group:<10} {case:<28} {} {} {} {g_theirs:>10.2} {} {} {} {}",
            cell(ours[0], 2, 10),
            cell(ours[1], 2, 10),
            cell(half, 2, 10),
            cell(ours[0].map(|g| g / g_theirs), 3, 14),
            cell(ours[1].map(|g| g / g_theirs), 3, 11),
            cell(half.map(|g| g / g_theirs), 3, 9),
            cell(coopmat.map(|g| g / g_theirs), 3, 13),
        );
    }
}

fn benches(c: &mut Criterion) {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    println!("adapter: {} ({:?})", gpu.adapter_info().name, gpu.adapter_info().device_type);
    bench_matmul(c, &gpu);
    bench_conv(c, &gpu);
    bench_attention(c, &gpu);
    bench_reductions(c, &gpu);
}

criterion_group!(kernels, benches, summary);
criterion_main!(kernels);
