//! Edits from a saved reference inversion against the reference edits
//! (tools/reference/make_edit_golden.py, with p2p_reference.py's controllers inside diffusers'
//! U-Net) on both tiny configs: Replace with self injection and Reweight, Refine, LocalBlend,
//! P2P-DD with weakening and DD without; and the identity edit reproducing the source branch.

mod diffusion_fixture;

use diffusion_fixture::edits::{edit_fixture_dir, reference_inversion, spec_of};
use diffusion_fixture::{model, relative_max_error, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::control::{EditController, EditSpec};
use lfvoid::diffusion::edit_sampling::EditRequest;
use lfvoid::diffusion::inversion::Inversion;
use lfvoid::ops::layout::narrow;
use lfvoid::Tensor;

/// Five guided steps whose attention maps the controllers rewrite: the inversion's 1e-3 budget
/// (float32 kernel differences grown by the steps' gain) holds for them too.
const TOLERANCE: f32 = 1e-3;

fn run(config: &str, spec: &EditSpec, inversion: &Inversion) -> (Tensor, String) {
    let sd = model(config);
    let mut controller = EditController::new(spec, sd.tokenizer(), sd.gpu()).unwrap();
    let kinds = format!("{:?}", controller.mappers()).to_lowercase();
    let prompts = std::iter::once(&spec.source_prompt).chain(&spec.target_prompts).cloned().collect();
    let request = EditRequest { prompts, steps: spec.num_steps, guidance: 7.5 };
    (sd.edit(inversion, &request, Some(&mut controller), &ProgressBar::hidden()).unwrap(), kinds)
}

fn check(config: &str) {
    let golden = Golden::read_files(&edit_fixture_dir(config), "edits");
    let inversion = reference_inversion(config);
    for (name, case) in golden.get(&["cases"]).as_object().unwrap() {
        let spec = spec_of(&case["spec"]);
        let (latents, kinds) = run(config, &spec, &inversion);
        let expected: Vec<String> =
            case["mappers"].as_array().unwrap().iter().map(|k| k.as_str().unwrap().to_string()).collect();
        assert_eq!(kinds, format!("{expected:?}").replace('"', ""), "{config} {name}: mapper kinds");
        let error = relative_max_error(&latents.to_vec_f32().unwrap(), &golden.values(&format!("{name}.latents")).1);
        println!("{config} {name}: relative max error {error:.2e} (tolerance {TOLERANCE:.0e})");
        assert!(error <= TOLERANCE, "{config} {name}: relative max error {error:.2e}");
        // On tiny-a the blend mask is partial, so LocalBlend must show; tiny-b's maps put every
        // cell above the threshold (a full mask), where blending is rightly a no-op.
        if !spec.blend_words.is_empty() && config == "tiny-a" {
            let unblended = EditSpec { blend_words: Vec::new(), ..spec.clone() };
            let (plain, _) = run(config, &unblended, &inversion);
            let change = relative_max_error(&plain.to_vec_f32().unwrap(), &golden.values(&format!("{name}.latents")).1);
            assert!(change > 10.0 * TOLERANCE, "{config} {name}: LocalBlend changed the latents by only {change:.2e}");
        }
    }
}

#[test]
fn tiny_a_edits_match_the_reference() {
    check("tiny-a");
}

#[test]
fn tiny_b_edits_match_the_reference() {
    check("tiny-b");
}

#[test]
fn identity_edit_reproduces_the_source_branch_exactly() {
    let inversion = reference_inversion("tiny-a");
    let prompt = "A red cylinder on a white table";
    let spec = EditSpec {
        cross_steps: 1.0,
        self_steps: 1.0,
        ..EditSpec::new(prompt, prompt, inversion.null_embeddings.len())
    };
    let (latents, _) = run("tiny-a", &spec, &inversion);
    let source = narrow(&latents, 0, 0, 1).unwrap().to_vec_f32().unwrap();
    let target = narrow(&latents, 0, 1, 1).unwrap().to_vec_f32().unwrap();
    assert_eq!(source, target, "same prompt with every map injected gives the source branch");
}
