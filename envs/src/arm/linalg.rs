//! The one piece of dense linear algebra the IK needs: solving a small symmetric positive-definite
//! system by Cholesky factorisation.

/// Solves `a · x = b` for a symmetric positive-definite 6×6 `a` (the damped `J·Jᵀ + λ²I`, which is
/// positive definite for any λ > 0, so the factorisation cannot fail).
pub fn solve_spd6(a: &[[f64; 6]; 6], b: &[f64; 6]) -> [f64; 6] {
    let mut l = [[0.0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                l[i][i] = (a[i][i] - s).max(1e-12).sqrt();
            } else {
                l[i][j] = (a[i][j] - s) / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        let s: f64 = (0..i).map(|k| l[i][k] * y[k]).sum();
        y[i] = (b[i] - s) / l[i][i];
    }
    let mut x = [0.0f64; 6];
    for i in (0..6).rev() {
        let s: f64 = (i + 1..6).map(|k| l[k][i] * x[k]).sum();
        x[i] = (y[i] - s) / l[i][i];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_known_system() {
        // a = mᵀm + I is SPD; check a·x reproduces b to 1e-10 (well above f64 rounding at this size).
        let m: [[f64; 6]; 6] = std::array::from_fn(|i| std::array::from_fn(|j| ((i * 7 + j * 3) % 5) as f64 - 2.0));
        let a: [[f64; 6]; 6] = std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..6).map(|k| m[k][i] * m[k][j]).sum::<f64>() + if i == j { 1.0 } else { 0.0 })
        });
        let b = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0];
        let x = solve_spd6(&a, &b);
        for i in 0..6 {
            let ax: f64 = (0..6).map(|j| a[i][j] * x[j]).sum();
            assert!((ax - b[i]).abs() < 1e-10, "row {i}: {ax} vs {}", b[i]);
        }
    }
}
