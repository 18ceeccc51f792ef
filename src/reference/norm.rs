//! Reference normalisation: contiguous groups normalised by their mean and population variance.

/// Normalises consecutive groups of `channels * spatial` values; `gamma`/`beta` index channels
/// within a sample (`groups_per_sample` groups each).
pub fn normalize_groups(
    x: &[f32],
    channels: usize,
    spatial: usize,
    groups_per_sample: usize,
    eps: f32,
    affine: Option<(&[f32], &[f32])>,
) -> Vec<f32> {
    let len = channels * spatial;
    x.chunks(len)
        .enumerate()
        .flat_map(|(group, chunk)| {
            let mean = chunk.iter().map(|&v| v as f64).sum::<f64>() / len as f64;
            let var = chunk.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / len as f64;
            let rstd = 1.0 / (var + eps as f64).sqrt();
            let first = (group % groups_per_sample) * channels;
            chunk
                .iter()
                .enumerate()
                .map(|(j, &v)| {
                    let y = (v as f64 - mean) * rstd;
                    match affine {
                        Some((g, b)) => (y * g[first + j / spatial] as f64 + b[first + j / spatial] as f64) as f32,
                        None => y as f32,
                    }
                })
                .collect::<Vec<_>>()
        })
        .collect()
}
