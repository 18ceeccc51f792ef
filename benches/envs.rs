//! Env steps per second, rendered at 84×84 for N = 1, 16, 64, 256 envs per task, with the same
//! steps without rendering as the in-run baseline (what the renderer costs on top of physics).
//! Throughput is reported in env steps: criterion's "elem/s" is steps/s.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use lfvoid_envs::render::{Renderer, RL_SIZE};
use lfvoid_envs::{EnvConfig, TaskKind, VecEnv};

/// Env counts measured.
const SIZES: [usize; 4] = [1, 16, 64, 256];

/// A fixed, varied action sequence of `dim` components (so every run steps through the same states).
fn actions(n: usize, t: usize, dim: usize) -> Vec<Vec<f32>> {
    (0..n)
        .map(|i| {
            let phase = (t as f32) * 0.3 + i as f32;
            (0..dim).map(|k| (phase * (0.7 + 0.3 * k as f32) + k as f32).sin()).collect()
        })
        .collect()
}

fn bench_task(c: &mut Criterion, task: TaskKind, device: &wgpu::Device, queue: &wgpu::Queue) {
    let mut group = c.benchmark_group(format!("envs/{task}"));
    group.sample_size(10).warm_up_time(std::time::Duration::from_secs(1));
    group.measurement_time(std::time::Duration::from_secs(3));
    for n in SIZES {
        group.throughput(Throughput::Elements(n as u64));
        for rendered in [true, false] {
            let renderer = rendered.then(|| Renderer::new(device, queue, RL_SIZE).expect("renderer"));
            let mut envs = VecEnv::new(EnvConfig::new(task), n, renderer).expect("vec env");
            envs.reset(&(0..n as u64).collect::<Vec<_>>()).expect("reset");
            let label = if rendered { "rendered_84" } else { "physics_only" };
            let mut t = 0;
            group.bench_function(BenchmarkId::new(label, n), |b| {
                b.iter(|| {
                    t += 1;
                    envs.step(&actions(n, t, envs.config().action_dim())).expect("step")
                })
            });
        }
    }
    group.finish();
}

fn bench_envs(c: &mut Criterion) {
    let (device, queue) = lfvoid_envs::gpu::headless_device().expect("a wgpu device");
    for task in TaskKind::ALL {
        bench_task(c, task, &device, &queue);
    }
}

criterion_group!(benches, bench_envs);
criterion_main!(benches);
