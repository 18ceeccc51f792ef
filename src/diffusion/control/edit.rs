//! [`EditController`]: an [`EditSpec`] checked against the tokenizer and turned into the
//! controller the sampling loop runs, composing prompt-to-prompt (cross replacement, self
//! injection, reweighting, LocalBlend) or, for a structure edit, P2P-DD / Directed Diffusion.

use std::collections::BTreeMap;
use std::ops::Range;

use super::align::refine_map;
use super::directed::{box_cells, gaussian, strength, token_mask, validate};
use super::effective::{EffectiveAppearance, EffectiveBlend, EffectiveEdit, EffectiveStructure};
use super::local_blend::{LocalBlend, THRESHOLD};
use super::mapper::{MapperKind, TokenMap};
use super::replace::replace_map;
use super::reweight::token_weights;
use super::steps::fraction_of;
use super::words::PromptTokens;
use super::{AttentionControl, BoundingBox, DirectedSpec, EditSpec, Site, StructureMode};
use crate::diffusion::tokenizer::{ClipTokenizer, CONTEXT_LENGTH};
use crate::diffusion::DiffusionError;
use crate::ops::attention_edit::{edit_cross, inject_self, probs_dims};
use crate::ops::edit_args::{BoxCells, CrossEdit, Directed};
use crate::{Error, Gpu, Result, Tensor};

/// Self-attention maps with more queries than this are never injected (a 64×64 map is gigabytes;
/// the reference code edits at most 32×32).
pub const MAX_SELF_PIXELS: usize = 32 * 32;

/// The controller of an edit. Acts on the conditional target rows of the CFG batch
/// `[uncond src, uncond tgt…, cond src, cond tgt…]`, reading the conditional source row.
///
/// Appearance edit (`spec.directed` None), at sampling step i of S:
/// - cross-attention, i < int(cross_steps · (S + 1)): the target's maps become the source's
///   mapped by Replace or Refine ([`EditController::mappers`]), times the reweight factors;
/// - self-attention, int(S · 0) ≤ i < int(S · self_steps), maps of at most 32×32 queries: the
///   source's maps;
/// - LocalBlend when `blend_words` is not empty (see [`super::local_blend`]).
///
/// Structure edit (`spec.directed` Some), for i < `steps`: Directed Diffusion on every
/// cross-attention layer, applied to the source's maps mapped onto the target (P2P-DD) or to the
/// target's own (DD); no other control.
///
/// `wants` declines every call it would not change: self-attention outside the injection window
/// or over 32×32 queries (so the fused kernel runs there), cross-attention outside the active
/// steps (except the maps LocalBlend sums: cross maps of at most 32×32 queries outside the middle
/// block, every step).
pub struct EditController {
    mappers: Vec<MapperKind>,
    effective: EffectiveEdit,
    num_steps: usize,
    targets: usize,
    mode: Mode,
}

enum Mode {
    Appearance(Appearance),
    Structure(Structure),
}

struct Appearance {
    cross_until: usize,
    self_steps: Range<usize>,
    mapper: Tensor,
    tokens: Tensor,
    blend: Option<LocalBlend>,
}

struct Structure {
    steps: usize,
    bbox: BoundingBox,
    weaken: f32,
    mapper: Option<Tensor>,
    tokens: Tensor,
    gaussians: BTreeMap<(usize, usize), (BoxCells, Tensor)>,
}

impl EditController {
    /// Checks `spec` (prompts, words, fractions, box, tokens) and uploads its tables to `gpu`.
    pub fn new(spec: &EditSpec, tokenizer: &ClipTokenizer, gpu: &Gpu) -> Result<Self, DiffusionError> {
        if spec.target_prompts.is_empty() {
            return Err(DiffusionError::NoTargets);
        }
        let source = PromptTokens::new(tokenizer, &spec.source_prompt)?;
        let targets =
            spec.target_prompts.iter().map(|p| PromptTokens::new(tokenizer, p)).collect::<Result<Vec<_>, _>>()?;
        let maps = targets.iter().map(|t| token_map(&source, t)).collect::<Result<Vec<_>, _>>()?;
        let mapper = Tensor::from_f32(
            gpu,
            &maps.iter().flat_map(|m| m.weights.iter().copied()).collect::<Vec<_>>(),
            [maps.len(), CONTEXT_LENGTH, CONTEXT_LENGTH],
        )?;
        let mappers: Vec<MapperKind> = maps.iter().map(|m| m.kind).collect();
        let (mode, effective) = match &spec.directed {
            None => {
                let (appearance, reweight) = Appearance::new(spec, gpu, &source, &targets, &maps, mapper)?;
                let effective = EffectiveEdit::Appearance(appearance.effective(spec, &mappers, reweight));
                (Mode::Appearance(appearance), effective)
            }
            Some(directed) => {
                let structure = Structure::new(spec, directed, gpu, &targets, &maps, mapper)?;
                let effective = EffectiveEdit::Structure(EffectiveStructure {
                    mode: directed.mode,
                    mappers: mappers.clone(),
                    steps: directed.steps,
                    strengthened: targets.iter().map(|t| positions(&token_mask(t, directed))).collect(),
                    strength: (0..directed.steps).map(|i| strength(i, directed.steps)).collect(),
                    weaken: directed.weaken,
                });
                (Mode::Structure(structure), effective)
            }
        };
        Ok(Self { mappers, effective, num_steps: spec.num_steps, targets: targets.len(), mode })
    }

    /// The mapper chosen for each target prompt, in batch order: Replace when its word count
    /// equals the source's, Refine otherwise.
    pub fn mappers(&self) -> &[MapperKind] {
        &self.mappers
    }

    /// What the controller does over the run, resolved against the prompts and the step count.
    pub fn effective(&self) -> &EffectiveEdit {
        &self.effective
    }

    /// Errors unless `site` belongs to the run and batch this controller was built for.
    fn check(&self, site: &Site, probs: &Tensor) -> Result<()> {
        let dims = probs_dims("attention edit", probs, site.cond_start)?;
        let why = if site.num_steps != self.num_steps {
            format!("the run has {} steps but the edit was set up for {}", site.num_steps, self.num_steps)
        } else if dims.targets() != self.targets {
            format!("the batch holds {} target rows but the edit has {} target prompts", dims.targets(), self.targets)
        } else if site.cross && dims.lk != CONTEXT_LENGTH {
            format!("cross-attention has {} keys, but prompts are {CONTEXT_LENGTH} tokens", dims.lk)
        } else {
            return Ok(());
        };
        Err(Error::InvalidArgument { op: "attention edit", why })
    }
}

/// Errors unless `value` is a finite fraction in [0, 1].
fn step_fraction(name: &'static str, value: f32) -> Result<f32, DiffusionError> {
    if value.is_nan() {
        return Err(DiffusionError::NotFinite { name: name.into(), value });
    }
    if !(0.0..=1.0).contains(&value) {
        return Err(DiffusionError::StepFraction { name, value });
    }
    Ok(value)
}

/// Per target prompt, the (token position, factor) pairs of the reweighting.
type Reweighted = Vec<Vec<(usize, f32)>>;

/// The token positions where `mask` is not 0.
fn positions(mask: &[f32]) -> Vec<usize> {
    mask.iter().enumerate().filter(|(_, &v)| v != 0.0).map(|(i, _)| i).collect()
}

/// The [T, 3, 77] token table: per target, alpha, weight and the strengthened mask.
fn token_table(gpu: &Gpu, rows: impl Iterator<Item = [Vec<f32>; 3]>) -> Result<Tensor, DiffusionError> {
    let values: Vec<f32> = rows.flat_map(|row| row.into_iter().flatten()).collect();
    let targets = values.len() / (3 * CONTEXT_LENGTH);
    Ok(Tensor::from_f32(gpu, &values, [targets, 3, CONTEXT_LENGTH])?)
}

impl Appearance {
    fn new(
        spec: &EditSpec,
        gpu: &Gpu,
        source: &PromptTokens,
        targets: &[PromptTokens],
        maps: &[TokenMap],
        mapper: Tensor,
    ) -> Result<(Self, Reweighted), DiffusionError> {
        let cross = step_fraction("cross_steps", spec.cross_steps)?;
        let self_fraction = step_fraction("self_steps", spec.self_steps)?;
        let mut rows = Vec::with_capacity(targets.len());
        let mut reweighted = Vec::with_capacity(targets.len());
        for (target, map) in targets.iter().zip(maps) {
            let weights = token_weights(target, &spec.reweight)?;
            reweighted.push(weights.iter().enumerate().filter(|(_, &w)| w != 1.0).map(|(i, &w)| (i, w)).collect());
            rows.push([map.alpha.clone(), weights, vec![0.0; CONTEXT_LENGTH]]);
        }
        let blend = if spec.blend_words.is_empty() {
            None
        } else {
            let prompts: Vec<PromptTokens> = std::iter::once(source.clone()).chain(targets.iter().cloned()).collect();
            Some(LocalBlend::new(gpu, &spec.blend_words, &prompts, spec.num_steps)?)
        };
        let appearance = Self {
            cross_until: fraction_of(cross, spec.num_steps + 1),
            self_steps: fraction_of(0.0, spec.num_steps)..fraction_of(self_fraction, spec.num_steps),
            mapper,
            tokens: token_table(gpu, rows.into_iter())?,
            blend,
        };
        Ok((appearance, reweighted))
    }

    /// The record of this edit's windows and tables.
    fn effective(&self, spec: &EditSpec, mappers: &[MapperKind], reweight: Reweighted) -> EffectiveAppearance {
        EffectiveAppearance {
            mappers: mappers.to_vec(),
            cross_replace_until: self.cross_until,
            self_inject: [self.self_steps.start, self.self_steps.end],
            max_self_pixels: MAX_SELF_PIXELS,
            reweight,
            blend: self.blend.as_ref().map(|blend| EffectiveBlend {
                words: spec.blend_words.clone(),
                positions: blend.positions().to_vec(),
                start_step: blend.start_step(),
                threshold: THRESHOLD,
            }),
        }
    }

    fn wants(&self, site: &Site) -> bool {
        if site.cross {
            site.step < self.cross_until || self.blend.as_ref().is_some_and(|b| b.wants(site))
        } else {
            self.self_steps.contains(&site.step) && site.res.0 * site.res.1 <= MAX_SELF_PIXELS
        }
    }

    fn edit(&mut self, site: &Site, probs: &mut Tensor) -> Result<()> {
        if !site.cross {
            *probs = inject_self(probs, site.cond_start)?;
            return Ok(());
        }
        if site.step < self.cross_until {
            let edit = CrossEdit { mapper: Some(&self.mapper), tokens: &self.tokens, directed: None };
            *probs = edit_cross(probs, site.cond_start, &edit)?;
        }
        match &mut self.blend {
            Some(blend) if blend.wants(site) => blend.accumulate(site, probs),
            _ => Ok(()),
        }
    }
}

impl Structure {
    fn new(
        spec: &EditSpec,
        directed: &DirectedSpec,
        gpu: &Gpu,
        targets: &[PromptTokens],
        maps: &[TokenMap],
        mapper: Tensor,
    ) -> Result<Self, DiffusionError> {
        validate(directed)?;
        if !spec.reweight.is_empty() {
            return Err(DiffusionError::NotInStructureEdit { setting: "reweight" });
        }
        if !spec.blend_words.is_empty() {
            return Err(DiffusionError::NotInStructureEdit { setting: "blend words" });
        }
        let rows = targets
            .iter()
            .zip(maps)
            .map(|(target, map)| [map.alpha.clone(), vec![1.0; CONTEXT_LENGTH], token_mask(target, directed)]);
        Ok(Self {
            steps: directed.steps,
            bbox: directed.bbox,
            weaken: directed.weaken,
            mapper: (directed.mode == StructureMode::P2pDd).then_some(mapper),
            tokens: token_table(gpu, rows)?,
            gaussians: BTreeMap::new(),
        })
    }

    fn wants(&self, site: &Site) -> bool {
        site.cross && site.step < self.steps
    }

    fn edit(&mut self, site: &Site, probs: &mut Tensor) -> Result<()> {
        if !self.gaussians.contains_key(&site.res) {
            let cells = box_cells(&self.bbox, site.res);
            let mut values = gaussian(cells.height, cells.width);
            values.resize(values.len().max(1), 0.0);
            let table = Tensor::from_f32(probs.gpu(), &values, [values.len()])?;
            self.gaussians.insert(site.res, (cells, table));
        }
        let (cells, gauss) = &self.gaussians[&site.res];
        let directed = Directed {
            map_width: site.res.1,
            cells: *cells,
            gauss,
            strength: strength(site.step, self.steps),
            weaken: self.weaken,
        };
        let edit = CrossEdit { mapper: self.mapper.as_ref(), tokens: &self.tokens, directed: Some(directed) };
        *probs = edit_cross(probs, site.cond_start, &edit)?;
        Ok(())
    }
}

impl AttentionControl for EditController {
    fn wants(&self, site: &Site) -> bool {
        match &self.mode {
            Mode::Appearance(a) => a.wants(site),
            Mode::Structure(s) => s.wants(site),
        }
    }

    fn edit(&mut self, site: &Site, probs: &mut Tensor) -> Result<()> {
        self.check(site, probs)?;
        match &mut self.mode {
            Mode::Appearance(a) => a.edit(site, probs),
            Mode::Structure(s) => s.edit(site, probs),
        }
    }

    fn end_step(&mut self, step: usize, latents: &mut Tensor) -> Result<()> {
        match &mut self.mode {
            Mode::Appearance(Appearance { blend: Some(blend), .. }) => blend.end_step(step, latents),
            _ => Ok(()),
        }
    }

    /// Every edit here is per head: self injection copies each head's map, the cross edits and
    /// Directed Diffusion rewrite each head's rows alike, and LocalBlend sums over heads.
    fn edits_heads_alike(&self, _site: &Site) -> bool {
        true
    }
}

/// The token map of `target` on `source`: Replace when the prompts have the same number of words,
/// Refine otherwise.
fn token_map(source: &PromptTokens, target: &PromptTokens) -> Result<TokenMap, DiffusionError> {
    if source.words.len() == target.words.len() {
        replace_map(source, target)
    } else {
        Ok(refine_map(source, target))
    }
}
