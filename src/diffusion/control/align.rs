//! Prompt-to-prompt's Refine mapper, as its `seq_aligner.get_refinement_mapper` builds it: the two
//! prompts' token sequences as the tokenizer writes them, unpadded (start token, the words'
//! tokens, end token), aligned by global sequence alignment (Needleman–Wunsch with gap 0, match 1,
//! mismatch −1). A target token aligned to an equal source token reads that token's maps; every
//! other token of the target's sequence keeps its own (alpha 0). The padding after the target's
//! end token reads the source's maps at the same position (alpha 1). With a gap costing nothing
//! a mismatch is never worth aligning, so only equal tokens pair up.
use super::mapper::{MapperKind, TokenMap};
use super::words::PromptTokens;
use crate::diffusion::tokenizer::CONTEXT_LENGTH;

const GAP: i32 = 0;
const MATCH: i32 = 1;
const MISMATCH: i32 = -1;

/// For each target token, the source token it is aligned to, if any. Among equally good
/// alignments the traceback (from the ends) prefers leaving the target token unmatched, then
/// skipping the source token, then pairing them, so ties resolve towards the earliest matches.
pub fn align(source: &[u32], target: &[u32]) -> Vec<Option<usize>> {
    let (n, m) = (source.len(), target.len());
    let mut score = vec![vec![0i32; m + 1]; n + 1];
    for i in 0..=n {
        for j in 0..=m {
            score[i][j] = match (i, j) {
                (0, _) => GAP * j as i32,
                (_, 0) => GAP * i as i32,
                _ => {
                    let pair = if source[i - 1] == target[j - 1] { MATCH } else { MISMATCH };
                    (score[i][j - 1] + GAP).max(score[i - 1][j] + GAP).max(score[i - 1][j - 1] + pair)
                }
            };
        }
    }
    let mut aligned = vec![None; m];
    let (mut i, mut j) = (n, m);
    while i > 0 && j > 0 {
        if score[i][j] == score[i][j - 1] + GAP {
            j -= 1;
        } else if score[i][j] == score[i - 1][j] + GAP {
            i -= 1;
        } else {
            aligned[j - 1] = (source[i - 1] == target[j - 1]).then_some(i - 1);
            i -= 1;
            j -= 1;
        }
    }
    aligned
}

/// The Refine mapping of `target` onto `source`.
pub fn refine_map(source: &PromptTokens, target: &PromptTokens) -> TokenMap {
    let mut map = TokenMap::empty(MapperKind::Refine);
    let (source_ids, target_ids) = (&source.ids[..=source.eos], &target.ids[..=target.eos]);
    for (t, s) in align(source_ids, target_ids).into_iter().enumerate() {
        if let Some(s) = s {
            map.link(s, t, 1.0);
        }
    }
    for t in target_ids.len()..CONTEXT_LENGTH {
        map.link(t, t, 1.0);
    }
    map
}
