//! CLIP's byte-level BPE tokenizer as Stable Diffusion 1.x uses it (transformers `CLIPTokenizer`):
//! NFC, whitespace runs to one space, lower case, CLIP's pre-tokeniser regex, bytes mapped to
//! printable characters, BPE with `</w>` word ends; then BOS, at most 75 tokens, EOS, and EOS
//! padding to 77.

use std::path::Path;

use tokenizers::models::bpe::BPE;
use tokenizers::normalizers::replace::ReplacePattern;
use tokenizers::normalizers::{Lowercase, Replace, Sequence as NormalizerSequence, NFC};
use tokenizers::pre_tokenizers::byte_level::ByteLevel;
use tokenizers::pre_tokenizers::sequence::Sequence as PreTokenizerSequence;
use tokenizers::pre_tokenizers::split::{Split, SplitPattern};
use tokenizers::{AddedToken, SplitDelimiterBehavior, Tokenizer};

use crate::diffusion::error::{DiffusionError, Result};

/// Tokens per prompt the text encoder reads, BOS and EOS included.
pub const CONTEXT_LENGTH: usize = 77;
/// The start-of-text token.
pub const BOS_TOKEN: &str = "<|startoftext|>";
/// The end-of-text token, also used for padding in SD 1.x.
pub const EOS_TOKEN: &str = "<|endoftext|>";

/// CLIP's pre-tokeniser: the special tokens, English contractions, letter runs, single digits, and
/// runs of other non-space characters; everything between matches (whitespace) is dropped.
const CLIP_PRE_TOKENIZER_PATTERN: &str =
    r"<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+";

/// A prompt as the text encoder reads it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TokenizedPrompt {
    /// BOS, the prompt's tokens, EOS, then EOS padding: always [`CONTEXT_LENGTH`] ids.
    pub ids: Vec<u32>,
    /// Set when the prompt did not fit and its tail was cut off.
    pub truncation: Option<Truncation>,
}

/// A prompt that was longer than the context: its last tokens were dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Truncation {
    /// The prompt's length in tokens, without BOS and EOS.
    pub prompt_tokens: usize,
    /// How many tokens from the end were dropped.
    pub dropped_tokens: usize,
}

impl std::fmt::Display for Truncation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the prompt is {} tokens long but CLIP reads at most {}; its last {} tokens were dropped \
             (shorten the prompt to keep them)",
            self.prompt_tokens,
            CONTEXT_LENGTH - 2,
            self.dropped_tokens
        )
    }
}

/// CLIP's BPE tokenizer, built from a tokenizer folder's vocab.json and merges.txt, or from its
/// tokenizer.json alone (as transformers 5 saves a tokenizer).
#[derive(Debug, Clone)]
pub struct ClipTokenizer {
    inner: Tokenizer,
    bos_id: u32,
    eos_id: u32,
}

impl ClipTokenizer {
    /// Loads `dir/vocab.json` and `dir/merges.txt` (a diffusers folder's tokenizer/ subfolder, a
    /// hub CLIP folder), or where those are missing `dir/tokenizer.json` (a folder saved by
    /// transformers 5). A tokenizer_config.json there, if any, must pad with EOS as SD 1.x does
    /// (SD 2.x pads with `!`, which this tokenizer does not do).
    pub fn from_dir(dir: &Path) -> Result<Self> {
        check_pad_token(&dir.join("tokenizer_config.json"))?;
        let (vocab, merges, json) = (dir.join("vocab.json"), dir.join("merges.txt"), dir.join("tokenizer.json"));
        if !(vocab.is_file() && merges.is_file()) && json.is_file() {
            return Self::from_tokenizer_json(&json);
        }
        if !vocab.is_file() && !json.is_file() {
            return Err(tokenizer_error(
                &vocab,
                "the file does not exist, nor does tokenizer.json beside it; give a tokenizer folder",
            ));
        }
        Self::from_files(&vocab, &merges)
    }

    /// Loads the BPE vocabulary and merges of a `tokenizer.json` (the tokenizers library's file);
    /// its normaliser and pre-tokeniser must be CLIP's, which this tokenizer applies itself.
    pub fn from_tokenizer_json(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| DiffusionError::io(path, e))?;
        let json: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| tokenizer_error(path, &format!("not valid JSON: {e}")))?;
        let model = &json["model"];
        if model["type"] != "BPE" || model["end_of_word_suffix"] != "</w>" {
            return Err(tokenizer_error(
                path,
                &format!(
                    "its model is {} with end-of-word suffix {}, not CLIP's BPE with `</w>`",
                    model["type"], model["end_of_word_suffix"]
                ),
            ));
        }
        let vocab: std::collections::HashMap<String, u32> = serde_json::from_value(model["vocab"].clone())
            .map_err(|e| tokenizer_error(path, &format!("`model.vocab` is not a token → id map: {e}")))?;
        let merges = model["merges"]
            .as_array()
            .ok_or_else(|| tokenizer_error(path, "`model.merges` is not a list"))?
            .iter()
            .map(|merge| match merge {
                serde_json::Value::String(pair) => pair.split_once(' ').map(|(a, b)| (a.to_string(), b.to_string())),
                serde_json::Value::Array(pair) => match &pair[..] {
                    [serde_json::Value::String(a), serde_json::Value::String(b)] => Some((a.clone(), b.clone())),
                    _ => None,
                },
                _ => None,
            })
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| tokenizer_error(path, "a `model.merges` entry is neither \"a b\" nor [\"a\", \"b\"]"))?;
        let vocab: tokenizers::models::bpe::Vocab = vocab.into_iter().collect();
        Self::from_bpe(BPE::builder().vocab_and_merges(vocab, merges), path)
    }

    /// Loads the vocabulary (token → id JSON) and the merge list (one "a b" pair per line, an
    /// optional `#version` header first).
    pub fn from_files(vocab: &Path, merges: &Path) -> Result<Self> {
        for path in [vocab, merges] {
            if !path.is_file() {
                return Err(tokenizer_error(path, "the file does not exist"));
            }
        }
        let (vocab_str, merges_str) = (utf8_path(vocab)?, utf8_path(merges)?);
        Self::from_bpe(BPE::from_file(vocab_str, merges_str), vocab)
    }

    /// CLIP's tokenizer around the BPE model `builder` makes; `vocab` names the source in errors.
    fn from_bpe(builder: tokenizers::models::bpe::BpeBuilder, vocab: &Path) -> Result<Self> {
        let model = builder
            .end_of_word_suffix("</w>".into())
            .unk_token(EOS_TOKEN.into())
            .build()
            .map_err(|e| tokenizer_error(vocab, &format!("cannot build the BPE model: {e}")))?;
        let lookup = |token: &str| {
            tokenizers::Model::token_to_id(&model, token)
                .ok_or_else(|| tokenizer_error(vocab, &format!("the vocabulary has no `{token}` entry")))
        };
        let (bos_id, eos_id) = (lookup(BOS_TOKEN)?, lookup(EOS_TOKEN)?);

        let mut inner = Tokenizer::new(model);
        inner.with_normalizer(Some(clip_normalizer(vocab)?));
        inner.with_pre_tokenizer(Some(clip_pre_tokenizer(vocab)?));
        inner.add_special_tokens(&[AddedToken::from(BOS_TOKEN, true), AddedToken::from(EOS_TOKEN, true)]);
        Ok(Self { inner, bos_id, eos_id })
    }

    /// The start-of-text id (49406 for CLIP's vocabulary).
    pub fn bos_id(&self) -> u32 {
        self.bos_id
    }

    /// The end-of-text and padding id (49407 for CLIP's vocabulary).
    pub fn eos_id(&self) -> u32 {
        self.eos_id
    }

    /// Tokenizes `prompt` to [`CONTEXT_LENGTH`] ids; a prompt over 75 tokens keeps its first 75 and
    /// reports the rest in [`TokenizedPrompt::truncation`] (the library never prints).
    pub fn encode(&self, prompt: &str) -> Result<TokenizedPrompt> {
        let encoding = self
            .inner
            .encode(prompt, false)
            .map_err(|source| DiffusionError::Encode { prompt: prompt.to_string(), source })?;
        let tokens = encoding.get_ids();
        let room = CONTEXT_LENGTH - 2;
        let kept = tokens.len().min(room);
        let mut ids = Vec::with_capacity(CONTEXT_LENGTH);
        ids.push(self.bos_id);
        ids.extend_from_slice(&tokens[..kept]);
        ids.resize(CONTEXT_LENGTH, self.eos_id);
        let truncation = (tokens.len() > room)
            .then(|| Truncation { prompt_tokens: tokens.len(), dropped_tokens: tokens.len() - room });
        Ok(TokenizedPrompt { ids, truncation })
    }
}

/// NFC, whitespace runs to one space, lower case.
fn clip_normalizer(vocab: &Path) -> Result<NormalizerSequence> {
    let whitespace = Replace::new(ReplacePattern::Regex(r"\s+".into()), " ")
        .map_err(|e| tokenizer_error(vocab, &format!("whitespace pattern: {e}")))?;
    Ok(NormalizerSequence::new(vec![NFC.into(), whitespace.into(), Lowercase.into()]))
}

/// CLIP's split (matches kept), then bytes to printable characters without a prefix space.
fn clip_pre_tokenizer(vocab: &Path) -> Result<PreTokenizerSequence> {
    let split =
        Split::new(SplitPattern::Regex(CLIP_PRE_TOKENIZER_PATTERN.into()), SplitDelimiterBehavior::Removed, true)
            .map_err(|e| tokenizer_error(vocab, &format!("pre-tokeniser pattern: {e}")))?;
    Ok(PreTokenizerSequence::new(vec![split.into(), ByteLevel::new(false, false, false).into()]))
}

/// Accepts a missing file (CLIPTokenizer's default pad token is EOS) or one whose `pad_token`
/// (a string or an added-token object) is EOS.
fn check_pad_token(config: &Path) -> Result<()> {
    let text = match std::fs::read_to_string(config) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(DiffusionError::io(config, e)),
    };
    let json: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| tokenizer_error(config, &format!("not valid JSON: {e}")))?;
    let pad = match json.get("pad_token") {
        None | Some(serde_json::Value::Null) => return Ok(()),
        Some(token) => token.get("content").unwrap_or(token),
    };
    if pad.as_str() == Some(EOS_TOKEN) {
        Ok(())
    } else {
        Err(tokenizer_error(
            config,
            &format!("pad_token is {pad}, but SD 1.x pads with {EOS_TOKEN:?}; this tokenizer is for another model"),
        ))
    }
}

fn utf8_path(path: &Path) -> Result<&str> {
    path.to_str().ok_or_else(|| tokenizer_error(path, "the path is not valid UTF-8; move the folder"))
}

fn tokenizer_error(path: &Path, message: &str) -> DiffusionError {
    DiffusionError::Tokenizer { path: path.to_path_buf(), message: message.to_string() }
}
