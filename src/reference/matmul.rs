//! Reference matrix product, accumulated in f64.

/// C [batch, M, N] = A [batch, M, K] @ B [batch, K, N], all contiguous.
pub fn matmul(a: &[f32], b: &[f32], batch: usize, m: usize, n: usize, k: usize) -> Vec<f32> {
    let mut c = vec![0.0; batch * m * n];
    for z in 0..batch {
        for i in 0..m {
            for j in 0..n {
                let mut acc = 0.0f64;
                for p in 0..k {
                    acc += a[(z * m + i) * k + p] as f64 * b[(z * k + p) * n + j] as f64;
                }
                c[(z * m + i) * n + j] = acc as f32;
            }
        }
    }
    c
}

/// The [rows, cols] matrices of a batch, each transposed.
pub fn transpose(x: &[f32], batch: usize, rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0.0; x.len()];
    for z in 0..batch {
        for r in 0..rows {
            for c in 0..cols {
                out[(z * cols + c) * rows + r] = x[(z * rows + r) * cols + c];
            }
        }
    }
    out
}
