//! CLIP tokenizer: ids identical to transformers' CLIPTokenizer for every fixture prompt, and the
//! truncation report for prompts over 75 tokens.

use std::path::{Path, PathBuf};

use lfvoid::diffusion::tokenizer::{ClipTokenizer, Truncation, CONTEXT_LENGTH};
use lfvoid::diffusion::DiffusionError;

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tokenizer")
}

fn tokenizer() -> ClipTokenizer {
    ClipTokenizer::from_dir(&fixture_dir()).expect("fixture tokenizer loads")
}

#[derive(serde::Deserialize)]
struct Case {
    prompt: String,
    ids: Vec<u32>,
}

#[test]
fn ids_match_transformers_for_every_fixture_prompt() {
    let text = std::fs::read_to_string(fixture_dir().join("prompts.json")).unwrap();
    let cases: Vec<Case> = serde_json::from_str(&text).unwrap();
    assert!(cases.len() >= 100, "the fixture holds {} prompts", cases.len());
    let tokenizer = tokenizer();
    let mismatches: Vec<String> = cases
        .iter()
        .filter_map(|case| {
            let ours = tokenizer.encode(&case.prompt).unwrap().ids;
            (ours != case.ids).then(|| format!("{:?}\n  ours   {:?}\n  theirs {:?}", case.prompt, ours, case.ids))
        })
        .collect();
    assert!(
        mismatches.is_empty(),
        "{} of {} prompts differ:\n{}",
        mismatches.len(),
        cases.len(),
        mismatches.join("\n")
    );
}

#[test]
fn special_ids_are_clips() {
    let tokenizer = tokenizer();
    assert_eq!((tokenizer.bos_id(), tokenizer.eos_id()), (49406, 49407));
    let empty = tokenizer.encode("").unwrap();
    assert_eq!(empty.ids.len(), CONTEXT_LENGTH);
    assert_eq!(empty.ids[0], 49406);
    assert!(empty.ids[1..].iter().all(|&id| id == 49407), "padding is EOS");
    assert_eq!(empty.truncation, None);
}

/// "a" is one token, so n repetitions are n content tokens; 75 fit between BOS and EOS.
#[test]
fn truncation_reports_the_dropped_tokens() {
    let tokenizer = tokenizer();
    let repeat = |n: usize| vec!["a"; n].join(" ");
    assert_eq!(tokenizer.encode(&repeat(75)).unwrap().truncation, None);
    assert_eq!(
        tokenizer.encode(&repeat(76)).unwrap().truncation,
        Some(Truncation { prompt_tokens: 76, dropped_tokens: 1 })
    );
    let long = tokenizer.encode(&repeat(80)).unwrap();
    let report = long.truncation.expect("80 tokens do not fit");
    assert_eq!(report.dropped_tokens, 5);
    assert!(report.to_string().contains("last 5 tokens were dropped"), "{report}");
    assert_eq!(long.ids.len(), CONTEXT_LENGTH);
    assert_eq!(long.ids[76], 49407, "EOS closes a truncated prompt");
}

#[test]
fn missing_files_are_a_tokenizer_error() {
    let dir = tempfile::tempdir().unwrap();
    match ClipTokenizer::from_dir(dir.path()) {
        Err(DiffusionError::Tokenizer { path, message }) => {
            assert!(path.ends_with("vocab.json"), "{path:?}");
            assert!(message.contains("does not exist"), "{message}");
        }
        other => panic!("expected a tokenizer error, got {:?}", other.err()),
    }
}

/// SD 2.x tokenizers pad with "!" (id 0); their folders are refused rather than padded wrongly.
#[test]
fn a_tokenizer_that_pads_otherwise_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for file in ["vocab.json", "merges.txt"] {
        std::fs::copy(fixture_dir().join(file), dir.path().join(file)).unwrap();
    }
    std::fs::write(dir.path().join("tokenizer_config.json"), r#"{"pad_token": "!"}"#).unwrap();
    match ClipTokenizer::from_dir(dir.path()) {
        Err(DiffusionError::Tokenizer { message, .. }) => {
            assert!(message.contains("pad_token"), "{message}")
        }
        other => panic!("expected a tokenizer error, got {:?}", other.err()),
    }
    let eos = r#"{"pad_token": {"content": "<|endoftext|>", "normalized": true}}"#;
    std::fs::write(dir.path().join("tokenizer_config.json"), eos).unwrap();
    ClipTokenizer::from_dir(dir.path()).unwrap();
}

/// Each tiny folder's own tokenizer/ gives the ids its golden text outputs were computed from.
#[test]
fn tiny_folder_tokenizers_give_the_golden_input_ids() {
    for name in ["tiny-a", "tiny-b"] {
        let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sd").join(name);
        let tokenizer = ClipTokenizer::from_dir(&folder.join("tokenizer")).unwrap();
        let golden: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(folder.join("golden.json")).unwrap()).unwrap();
        let bytes = std::fs::read(folder.join("golden.safetensors")).unwrap();
        let tensors = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let ids = tensors.tensor("text.input_ids").unwrap();
        assert_eq!(ids.dtype(), safetensors::Dtype::I32);
        let expected: Vec<u32> =
            ids.data().chunks_exact(4).map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u32).collect();
        let prompts = golden["text"]["prompts"].as_array().unwrap();
        assert_eq!(expected.len(), prompts.len() * CONTEXT_LENGTH);
        for (prompt, expected) in prompts.iter().zip(expected.chunks(CONTEXT_LENGTH)) {
            let ours = tokenizer.encode(prompt.as_str().unwrap()).unwrap();
            assert_eq!(ours.ids, expected, "{name}: {prompt}");
        }
    }
}
