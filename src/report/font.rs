//! The one font figures are labelled with: a system sans-serif TrueType font, registered with
//! plotters once per process.

use std::sync::OnceLock;

use lfvoid_envs::EnvError;
use plotters::style::FontStyle;

/// Where a sans-serif TrueType font is looked for (Debian's fonts-dejavu-core, Arch, macOS).
pub const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
];

/// Registers the font as plotters' "sans-serif"; the error ([`EnvError::NoFont`], the error of
/// the envs crate's output module, which every figure is written through) names where it was
/// looked for and how to install one.
pub fn register_font() -> Result<(), EnvError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let registered = REGISTERED.get_or_init(|| {
        FONT_PATHS.iter().find_map(|p| std::fs::read(p).ok()).is_some_and(|bytes| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, Box::leak(bytes.into_boxed_slice())).is_ok()
        })
    });
    if *registered {
        Ok(())
    } else {
        Err(EnvError::NoFont { paths: &FONT_PATHS })
    }
}
