//! The numbers a reward curve is judged by: whether each trajectory's score rises with its steps
//! (Spearman's rank correlation, last minus first) and whether the classifier ranks the
//! trajectories' last frames above their first (the area under the ROC curve).

/// Ranks of `values` from 1, ties given their mean rank.
fn ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        let mean_rank = (start + end + 1) as f64 / 2.0;
        order[start..end].iter().for_each(|&i| ranks[i] = mean_rank);
        start = end;
    }
    ranks
}

/// Spearman's rank correlation of `scores` with their index (the step); 0 for fewer than two
/// scores or a constant curve.
pub fn spearman_with_step(scores: &[f64]) -> f64 {
    let n = scores.len();
    if n < 2 {
        return 0.0;
    }
    let (x, y) = (ranks(&(0..n).map(|i| i as f64).collect::<Vec<_>>()), ranks(scores));
    let mean = (n as f64 + 1.0) / 2.0;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(&y) {
        sxy += (a - mean) * (b - mean);
        sxx += (a - mean).powi(2);
        syy += (b - mean).powi(2);
    }
    if syy == 0.0 {
        0.0
    } else {
        sxy / (sxx * syy).sqrt()
    }
}

/// The area under the ROC curve of `positives` against `negatives`: the chance a positive scores
/// above a negative, ties counting half.
pub fn auc(positives: &[f64], negatives: &[f64]) -> f64 {
    let pairs = (positives.len() * negatives.len()).max(1) as f64;
    let wins: f64 = positives
        .iter()
        .flat_map(|p| {
            negatives.iter().map(move |n| {
                if p > n {
                    1.0
                } else if p == n {
                    0.5
                } else {
                    0.0
                }
            })
        })
        .sum();
    wins / pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_monotone_reversed_and_tied_curves() {
        assert_eq!(spearman_with_step(&[0.0, 0.5, 3.0, 10.0]), 1.0);
        assert_eq!(spearman_with_step(&[4.0, 3.0, 2.0, 1.0]), -1.0);
        assert_eq!(spearman_with_step(&[1.0, 1.0, 1.0]), 0.0);
        // Mid-ranks (1, 4, 2.5, 2.5, 5) against steps' ranks 1..5: 6.5 / sqrt(10 * 9.5).
        let want = 6.5 / 95f64.sqrt();
        assert!((spearman_with_step(&[1.0, 3.0, 2.0, 2.0, 5.0]) - want).abs() < 1e-12);
    }

    #[test]
    fn auc_counts_pairs_and_half_ties() {
        assert_eq!(auc(&[3.0, 4.0], &[1.0, 2.0]), 1.0);
        assert_eq!(auc(&[1.0], &[2.0]), 0.0);
        assert_eq!(auc(&[2.0, 0.0], &[2.0, 1.0]), 0.375);
    }
}
