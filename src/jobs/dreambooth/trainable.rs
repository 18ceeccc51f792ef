//! The models a DreamBooth run fine-tunes, as trainable parameters: the U-Net of a diffusers
//! folder and, when asked for, its CLIP text encoder, built with the same
//! [`UNet2DConditionModel`] and [`ClipTextModel`] code over one [`ParamStore`] whose tensors track
//! gradients and are updated in place by the optimiser. One store means one AdamW, one gradient
//! norm and one checkpoint over both models, as diffusers' DreamBooth recipe chains their
//! parameters.

use std::collections::BTreeMap;

use crate::diffusion::clip_text::ClipTextModel;
use crate::diffusion::component::Component;
use crate::diffusion::config::{TextEncoderConfig, UNetConfig};
use crate::diffusion::unet::UNet2DConditionModel;
use crate::diffusion::Result;
use crate::nn::{Init, ParamStore, WeightStore, Weights};
use crate::{DType, Gpu, Tensor};

/// The text encoder's parameters sit under this key prefix in the shared store (U-Net keys are
/// diffusers' names, which never start with it); below it come the names
/// [`crate::diffusion::weights::load_component`] gives, without transformers' `text_model.`.
pub const TEXT_ENCODER_PREFIX: &str = "text_encoder";

/// The U-Net, and the text encoder when it is trained, every weight a leaf tensor of `params`.
pub struct TrainableModels {
    params: ParamStore,
    unet: UNet2DConditionModel,
    /// The trained text encoder and the key prefix its base file spelled its names with.
    text_encoder: Option<(ClipTextModel, &'static str)>,
}

/// Parameters are created as zeros and then overwritten with the checkpoint's values.
fn placeholder(_: &str, _: &[usize]) -> Init {
    Init::Constant(0.0)
}

/// Fills the parameters under `prefix` ("" for all) with `weights`' values of the same name
/// (without the prefix); every key of `weights` must be used.
fn fill(params: &ParamStore, prefix: &str, mut weights: WeightStore) -> Result<()> {
    for (name, param) in params.iter() {
        if let Some(key) = strip(name, prefix) {
            let host = weights.take(key, param.dims())?;
            params.write(name, &host.data)?;
        }
    }
    Ok(weights.finish()?)
}

/// `name` without `prefix` and its dot; None when it lies outside the prefix.
fn strip<'a>(name: &'a str, prefix: &str) -> Option<&'a str> {
    if prefix.is_empty() {
        return Some(name);
    }
    name.strip_prefix(prefix)?.strip_prefix('.')
}

impl TrainableModels {
    /// The U-Net of `config` over trainable copies of `weights` (every key must be used, with the
    /// shape the config asks for); the text encoder stays outside (frozen).
    pub fn new(gpu: &Gpu, weights: WeightStore, config: &UNetConfig) -> Result<Self> {
        let mut params = ParamStore::new(gpu, 0, placeholder);
        let unet = UNet2DConditionModel::new(&mut Weights::new(&mut params), config)?;
        fill(&params, "", weights)?;
        Ok(Self { params, unet, text_encoder: None })
    }

    /// Adds the text encoder of `config` over trainable copies of `weights` (keys as
    /// [`crate::diffusion::weights::load_component`] reads them), so that it trains too.
    pub fn with_text_encoder(mut self, weights: WeightStore, config: &TextEncoderConfig) -> Result<Self> {
        let encoder = ClipTextModel::new(&mut Weights::new(&mut self.params).at(TEXT_ENCODER_PREFIX), config)?;
        let spelling = weights.stripped_prefix();
        fill(&self.params, TEXT_ENCODER_PREFIX, weights)?;
        self.text_encoder = Some((encoder, spelling));
        Ok(self)
    }

    /// Turns the U-Net's gradient checkpointing on or off (see
    /// [`UNet2DConditionModel::set_gradient_checkpointing`]).
    pub fn set_gradient_checkpointing(&mut self, enabled: bool) {
        self.unet.set_gradient_checkpointing(enabled);
    }

    /// Runs the forward and backward passes at `dtype` while the parameters stay f32 (f16:
    /// mixed-precision training, each step reading f16 copies of the f32 master weights).
    pub fn set_compute_dtype(&mut self, dtype: DType) {
        self.unet.set_compute_dtype(dtype);
        if let Some((encoder, _)) = &mut self.text_encoder {
            encoder.set_compute_dtype(dtype);
        }
    }

    /// The float type the forward and backward passes run at.
    pub fn compute_dtype(&self) -> DType {
        self.unet.dtype()
    }

    /// Every trainable parameter: U-Net keys as diffusers names them, then the text encoder's
    /// under [`TEXT_ENCODER_PREFIX`].
    pub fn params(&self) -> &ParamStore {
        &self.params
    }

    /// The U-Net, reading the parameters' current values.
    pub fn unet(&self) -> &UNet2DConditionModel {
        &self.unet
    }

    /// The text encoder when it is trained.
    pub fn text_encoder(&self) -> Option<&ClipTextModel> {
        self.text_encoder.as_ref().map(|(encoder, _)| encoder)
    }

    /// The components whose weights this run trains (and writes in place of the base's).
    pub fn components(&self) -> Vec<Component> {
        let mut trained = vec![Component::Unet];
        trained.extend(self.text_encoder.is_some().then_some(Component::TextEncoder));
        trained
    }

    /// The U-Net's parameters by diffusers key, for writing them as a diffusers U-Net file.
    pub fn unet_tensors(&self) -> BTreeMap<String, Tensor> {
        self.params
            .iter()
            .filter(|(k, _)| strip(k, TEXT_ENCODER_PREFIX).is_none())
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect()
    }

    /// The trained text encoder's parameters by transformers' key, spelled as its base file spelled
    /// them (with `text_model.` in front or without), for writing them as a `CLIPTextModel` file;
    /// empty when it is frozen.
    pub fn text_encoder_tensors(&self) -> BTreeMap<String, Tensor> {
        let prefix = self.text_encoder.as_ref().map_or("", |(_, spelling)| *spelling);
        self.params
            .iter()
            .filter_map(|(k, v)| Some((format!("{prefix}{}", strip(k, TEXT_ENCODER_PREFIX)?), v.clone())))
            .collect()
    }
}
