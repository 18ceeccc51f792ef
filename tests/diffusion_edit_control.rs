//! The attention-edit controllers: EditController against tools/reference/p2p_reference.py on the
//! committed fixture (tests/fixtures/control, written by make_control_golden.py), plus the word and
//! token mapping, the alignment, the box cells, the Gaussian, the step windows and every
//! validation error by hand.
//!
//! Tolerance: each edited entry is the same few f32 operations as in torch; the only differences
//! are the order of the 77-term mapper sums (einsum vs a sequential loop) and fused multiply-adds,
//! a few ulp of the largest entry, so 1e-6 relative max error. A wrong token, weight or cell moves
//! an entry by far more (maps are softmaxes over 77 tokens, entries ~1e-2).

mod diffusion_fixture;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use diffusion_fixture::{gpu, relative_max_error, Golden};
use lfvoid::diffusion::control::align::{align, refine_map};
use lfvoid::diffusion::control::directed::{box_cells, gaussian, strength, token_mask};
use lfvoid::diffusion::control::replace::replace_map;
use lfvoid::diffusion::control::steps::fraction_of;
use lfvoid::diffusion::control::{
    AttentionControl, BoundingBox, DirectedSpec, EditController, EditSpec, Location, MapperKind, Place, PromptTokens,
    Site, StructureMode,
};
use lfvoid::diffusion::tokenizer::ClipTokenizer;
use lfvoid::diffusion::DiffusionError;
use lfvoid::ops::edit_args::BoxCells;
use lfvoid::Tensor;
use serde_json::Value;

const TOLERANCE: f32 = 1e-6;

fn tokenizer() -> &'static ClipTokenizer {
    static TOKENIZER: OnceLock<ClipTokenizer> = OnceLock::new();
    TOKENIZER.get_or_init(|| {
        ClipTokenizer::from_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tokenizer")).unwrap()
    })
}

fn golden() -> &'static Golden {
    static GOLDEN: OnceLock<Golden> = OnceLock::new();
    GOLDEN.get_or_init(|| {
        Golden::read_files(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/control"), "control")
    })
}

fn f32_of(v: &Value) -> f32 {
    v.as_f64().unwrap() as f32
}

fn usize_of(v: &Value) -> usize {
    v.as_u64().unwrap() as usize
}

/// An EditSpec from the fixture's JSON.
fn spec_of(v: &Value) -> EditSpec {
    let strings = |v: &Value| v.as_array().unwrap().iter().map(|s| s.as_str().unwrap().to_string()).collect();
    let directed = v["directed"].as_object().map(|d| {
        let b: Vec<f32> = d["bbox"].as_array().unwrap().iter().map(f32_of).collect();
        DirectedSpec {
            bbox: BoundingBox { x0: b[0], x1: b[1], y0: b[2], y1: b[3] },
            tokens: d["tokens"].as_array().unwrap().iter().map(usize_of).collect(),
            trailing: usize_of(&d["trailing"]),
            steps: usize_of(&d["steps"]),
            weaken: f32_of(&d["weaken"]),
            mode: if d["mode"] == "dd" { StructureMode::Dd } else { StructureMode::P2pDd },
        }
    });
    EditSpec {
        source_prompt: v["source_prompt"].as_str().unwrap().to_string(),
        target_prompts: strings(&v["target_prompts"]),
        num_steps: usize_of(&v["num_steps"]),
        cross_steps: f32_of(&v["cross_steps"]),
        self_steps: f32_of(&v["self_steps"]),
        reweight: v["reweight"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| (r[0].as_str().unwrap().to_string(), f32_of(&r[1])))
            .collect(),
        blend_words: strings(&v["blend_words"]),
        directed,
    }
}

fn place_of(name: &str) -> Place {
    match name {
        "down" => Place::Down,
        "mid" => Place::Mid,
        _ => Place::Up,
    }
}

fn site_of(v: &Value, heads: usize) -> Site {
    Site {
        step: usize_of(&v["step"]),
        num_steps: usize_of(&v["num_steps"]),
        at: Location {
            place: place_of(v["place"].as_str().unwrap()),
            block: usize_of(&v["block"]),
            layer: usize_of(&v["layer"]),
        },
        cross: v["cross"].as_bool().unwrap(),
        res: (usize_of(&v["res"][0]), usize_of(&v["res"][1])),
        heads,
        cond_start: usize_of(&v["cond_start"]),
    }
}

/// Edits `input` at `site` and returns the result's values.
fn run(controller: &mut EditController, site: &Site, input: &str) -> Vec<f32> {
    let mut probs = golden().tensor(input);
    assert!(controller.wants(site), "{input}: the controller wants {site:?}");
    controller.edit(site, &mut probs).unwrap();
    probs.to_vec_f32().unwrap()
}

#[test]
fn every_edit_matches_the_python_reference() {
    let cases = golden().get(&["cases"]).as_array().unwrap();
    assert_eq!(cases.len(), 16, "8 edits on 2 shapes");
    for case in cases {
        let name = format!("{} {}", case["name"].as_str().unwrap(), case["shape"].as_str().unwrap());
        let mut controller = EditController::new(&spec_of(&case["spec"]), tokenizer(), gpu()).unwrap();
        let kinds: Vec<&str> = controller
            .mappers()
            .iter()
            .map(|k| match k {
                MapperKind::Replace => "replace",
                MapperKind::Refine => "refine",
            })
            .collect();
        let want_kinds: Vec<&str> = case["mappers"].as_array().unwrap().iter().map(|k| k.as_str().unwrap()).collect();
        assert_eq!(kinds, want_kinds, "{name}: mappers");
        let heads = golden().values(case["input"].as_str().unwrap()).0[1];
        let got = run(&mut controller, &site_of(&case["site"], heads), case["input"].as_str().unwrap());
        let want = &golden().values(case["output"].as_str().unwrap()).1;
        let error = relative_max_error(&got, want);
        println!("{name}: relative max error {error:.2e}");
        assert!(error <= TOLERANCE, "{name}: relative max error {error:.2e} exceeds {TOLERANCE:.0e}");
    }
}

#[test]
fn local_blend_matches_the_python_reference_over_a_run() {
    let blend = golden().get(&["blend"]);
    let spec = spec_of(&blend["spec"]);
    let mut controller = EditController::new(&spec, tokenizer(), gpu()).unwrap();
    let heads = usize_of(&blend["heads"]);
    let (mut worst, mut blended_steps) = (0.0f32, 0);
    for step in 0..spec.num_steps {
        for s in blend["sites"].as_array().unwrap() {
            let key = format!("{step}.{}{}{}", s[0].as_str().unwrap(), s[1], s[2]);
            let site = Site {
                step,
                num_steps: spec.num_steps,
                at: Location {
                    place: place_of(s[0].as_str().unwrap()),
                    block: usize_of(&s[1]),
                    layer: usize_of(&s[2]),
                },
                cross: true,
                res: (usize_of(&blend["res"][0]), usize_of(&blend["res"][1])),
                heads,
                cond_start: usize_of(&blend["cond_start"]),
            };
            let mut probs = golden().tensor(&format!("blend.maps.{key}"));
            if controller.wants(&site) {
                controller.edit(&site, &mut probs).unwrap();
            }
            let got = probs.to_vec_f32().unwrap();
            match golden().try_values(&format!("blend.edited.{key}")) {
                Some((_, want)) => worst = worst.max(relative_max_error(&got, want)),
                None => assert_eq!(got, golden().values(&format!("blend.maps.{key}")).1, "{key}: unchanged"),
            }
        }
        let input = golden().values(&format!("blend.latents_in.{step}"));
        let mut latents = golden().tensor(&format!("blend.latents_in.{step}"));
        controller.end_step(step, &mut latents).unwrap();
        let got = latents.to_vec_f32().unwrap();
        let Some((_, want)) = golden().try_values(&format!("blend.latents_out.{step}")) else {
            assert_eq!(got, input.1, "step {step}: before the blend starts the latents stay");
            continue;
        };
        blended_steps += 1;
        worst = worst.max(relative_max_error(&got, want));
        // Where the mask is 0 the target's latents are the source's, exactly.
        let plane = input.0[2] * input.0[3];
        let masks = &golden().values(&format!("blend.masks.{step}")).1;
        for c in 0..input.0[1] {
            for (i, &mask) in masks.iter().enumerate() {
                let (target, source) = (got[(input.0[1] + c) * plane + i], input.1[c * plane + i]);
                assert_eq!(mask == 0.0, target == source, "step {step} channel {c} cell {i}: mask {mask}");
            }
        }
        assert!(masks.contains(&0.0) && masks.contains(&1.0), "step {step}: the mask is partial");
    }
    println!("LocalBlend: relative max error {worst:.2e} over {blended_steps} blended steps");
    assert_eq!(blended_steps, 4, "int(0.2 * 5) = 1: steps 1..5 blend");
    assert!(worst <= TOLERANCE, "LocalBlend: relative max error {worst:.2e} exceeds {TOLERANCE:.0e}");
}

fn tokens(prompt: &str) -> PromptTokens {
    PromptTokens::new(tokenizer(), prompt).unwrap()
}

const SOURCE: &str = "a red cube on a white table";

fn appearance(targets: &[&str]) -> EditSpec {
    EditSpec {
        source_prompt: SOURCE.into(),
        target_prompts: targets.iter().map(|t| t.to_string()).collect(),
        num_steps: 50,
        cross_steps: 0.8,
        self_steps: 0.0,
        reweight: vec![],
        blend_words: vec![],
        directed: None,
    }
}

fn structure(bbox: [f32; 4], tokens: Vec<usize>) -> EditSpec {
    let [x0, x1, y0, y1] = bbox;
    EditSpec {
        directed: Some(DirectedSpec {
            bbox: BoundingBox { x0, x1, y0, y1 },
            tokens,
            trailing: 20,
            steps: 10,
            weaken: 0.01,
            mode: StructureMode::P2pDd,
        }),
        ..appearance(&[SOURCE])
    }
}

fn error_of(spec: &EditSpec) -> DiffusionError {
    match EditController::new(spec, tokenizer(), gpu()) {
        Ok(_) => panic!("{spec:?} was accepted"),
        Err(e) => e,
    }
}

fn site(step: usize, cross: bool, res: (usize, usize), place: Place) -> Site {
    Site { step, num_steps: 50, at: Location { place, block: 0, layer: 0 }, cross, res, heads: 2, cond_start: 2 }
}

#[test]
fn words_map_to_their_tokens_and_multi_token_words_share_a_word() {
    let t = tokens("a blueish cube on a white table.");
    let words: Vec<(&str, Vec<usize>)> =
        t.words.iter().map(|w| (w.text.as_str(), w.positions.clone().collect())).collect();
    assert_eq!(
        words,
        [
            ("a", vec![1]),
            ("blueish", vec![2, 3]),
            ("cube", vec![4]),
            ("on", vec![5]),
            ("a", vec![6]),
            ("white", vec![7]),
            ("table.", vec![8, 9])
        ]
    );
    assert_eq!(t.eos, 10);
    assert_eq!(t.positions_of("a", "reweight").unwrap(), [1, 6], "every occurrence");
    // The paper's Push prompt: "sks cube" are tokens 5 and 6 and the end token is 15.
    let push = tokens("a photo of a sks cube and a gripper on a white table");
    assert_eq!(
        (push.positions_of("sks", "t").unwrap(), push.positions_of("cube", "t").unwrap(), push.eos),
        (vec![5], vec![6], 15)
    );
}

#[test]
fn replace_weights_multi_token_words_by_one_over_their_length() {
    let map = replace_map(&tokens(SOURCE), &tokens("a blueish cube on a white table.")).unwrap();
    let w = |s: usize, t: usize| map.weights[s * 77 + t];
    assert_eq!((w(0, 0), w(1, 1), w(2, 2), w(2, 3), w(3, 4)), (1.0, 1.0, 0.5, 0.5, 1.0), "red -> blueish, cube");
    assert_eq!((w(7, 8), w(7, 9)), (0.5, 0.5), "table -> table.");
    assert_eq!((w(8, 10), w(74, 76)), (1.0, 1.0), "padding shifted by the two extra tokens");
    assert_eq!(map.weights.iter().filter(|&&v| v != 0.0).count(), 1 + 9 + 67, "no other link");
    assert!(map.alpha.iter().all(|&a| a == 1.0));
    let err = replace_map(&tokens(SOURCE), &tokens("a cube")).unwrap_err();
    assert!(matches!(err, DiffusionError::WordCount { source_words: 7, target_words: 2, .. }), "{err}");
}

#[test]
fn alignment_pairs_equal_tokens_and_breaks_ties_towards_the_earliest() {
    assert_eq!(align(&[1, 2, 3, 4], &[1, 3, 4]), [Some(0), Some(2), Some(3)]);
    assert_eq!(align(&[5, 7, 5, 9], &[5, 9]), [Some(0), Some(3)], "the first 5");
    assert_eq!(align(&[1, 2], &[3, 1, 4, 2]), [None, Some(0), None, Some(1)], "inserted tokens keep their own");
    let refine =
        EditController::new(&appearance(&["a red franka cube on a white table", SOURCE]), tokenizer(), gpu()).unwrap();
    assert_eq!(refine.mappers(), [MapperKind::Refine, MapperKind::Replace]);
}

/// The (source, target) links of a Refine map, in target order.
fn links(map: &lfvoid::diffusion::control::TokenMap) -> Vec<(usize, usize)> {
    (0..77).flat_map(|t| (0..77).filter(move |&s| map.weights[s * 77 + t] != 0.0).map(move |s| (s, t))).collect()
}

#[test]
fn refine_aligns_the_unpadded_sequences_with_multi_token_words() {
    // Source: <s> a red cube on a white table </s> (end token at 8). Target: <s> a blue ish red
    // cube on a white table . </s> (end token at 11): "blueish" and "table." are two tokens each.
    let target = tokens("a blueish red cube on a white table.");
    assert_eq!((tokens(SOURCE).eos, target.eos), (8, 11));
    let map = refine_map(&tokens(SOURCE), &target);
    let mut want = vec![(0, 0), (1, 1), (2, 4), (3, 5), (4, 6), (5, 7), (6, 8), (7, 9), (8, 11)];
    want.extend((12..77).map(|t| (t, t)));
    assert_eq!(links(&map), want, "the end token reads the source's end token; padding reads its own position");
    let unmatched: Vec<usize> = (0..77).filter(|&t| map.alpha[t] == 0.0).collect();
    assert_eq!(unmatched, [2, 3, 10], "\"blueish\" and \".\" keep their own maps");
    assert!(map.weights.iter().all(|&w| w == 0.0 || w == 1.0));

    // Words removed, one of them two tokens: <s> a blue ish cube on a white table . </s> onto
    // <s> a cube on a table </s>: the second "a" pairs with the source's second.
    let map = refine_map(&tokens("a blueish cube on a white table."), &tokens("a cube on a table"));
    let mut want = vec![(0, 0), (1, 1), (4, 2), (5, 3), (6, 4), (8, 5), (10, 6)];
    want.extend((7..77).map(|t| (t, t)));
    assert_eq!(links(&map), want);
    assert!(map.alpha.iter().all(|&a| a == 1.0), "every target token is matched");
}

#[test]
fn box_cells_and_the_gaussian_match_a_hand_computed_case() {
    let push = BoundingBox { x0: 0.5, x1: 0.7, y0: 0.7, y1: 0.9 };
    // 16 · 0.5 = 8, 16 · 0.7 = 11.2, 16 · 0.9 = 14.4; at 8: 4, 5.6, 7.2.
    assert_eq!(box_cells(&push, (16, 16)), BoxCells { top: 11, left: 8, height: 3, width: 3 });
    assert_eq!(box_cells(&push, (8, 8)), BoxCells { top: 5, left: 4, height: 2, width: 1 });
    // Non-square: columns from x on the width, rows from y on the height.
    let wide = BoundingBox { x0: 0.25, x1: 0.5, y0: 0.5, y1: 1.0 };
    assert_eq!(box_cells(&wide, (8, 12)), BoxCells { top: 4, left: 3, height: 4, width: 3 });
    let tiny = BoundingBox { x0: 0.1, x1: 0.2, y0: 0.1, y1: 0.2 };
    assert_eq!(box_cells(&tiny, (4, 4)).width, 0, "no cell at a coarse map");
    // 3x3: x = y = [0, 1.5, 3], centre 1, sigma 1.5: G = exp(-((x-1)² + (y-1)²) / 4.5) / (4.5 π).
    let g = gaussian(3, 3);
    let at = |dx2: f64, dy2: f64| ((-(dx2 + dy2) / 4.5).exp() / (4.5 * std::f64::consts::PI)) as f32;
    assert_eq!(
        g,
        [
            at(1.0, 1.0),
            at(1.0, 0.25),
            at(1.0, 4.0),
            at(0.25, 1.0),
            at(0.25, 0.25),
            at(0.25, 4.0),
            at(4.0, 1.0),
            at(4.0, 0.25),
            at(4.0, 4.0)
        ]
    );
    assert!((g[0] - 0.045354).abs() < 1e-6, "{}", g[0]);
    assert!(gaussian(0, 3).is_empty());
    assert_eq!((strength(0, 10), strength(9, 10), strength(1, 4), strength(0, 1)), (4.5, 0.0, 3.0, 4.5));
}

#[test]
fn trailing_tokens_start_at_the_end_token_and_stop_at_76() {
    let push = tokens("a photo of a sks cube and a gripper on a white table");
    let directed = |trailing| DirectedSpec {
        bbox: BoundingBox { x0: 0.5, x1: 0.7, y0: 0.7, y1: 0.9 },
        tokens: vec![5, 6],
        trailing,
        steps: 10,
        weaken: 0.01,
        mode: StructureMode::P2pDd,
    };
    let on = |mask: Vec<f32>| -> Vec<usize> { (0..77).filter(|&i| mask[i] == 1.0).collect() };
    assert_eq!(
        on(token_mask(&push, &directed(30))),
        [vec![5, 6], (15..45).collect()].concat(),
        "the paper's {{5, 6, 15..44}}"
    );
    assert_eq!(on(token_mask(&push, &directed(100))), [vec![5, 6], (15..77).collect()].concat());
}

#[test]
fn step_windows_follow_the_reference_arithmetic() {
    assert_eq!(
        (fraction_of(0.8, 51), fraction_of(0.2, 50), fraction_of(0.7, 10), fraction_of(1.0, 50)),
        (40, 10, 7, 50)
    );
    let controller = EditController::new(
        &EditSpec { self_steps: 0.5, ..appearance(&["a green cube on a white table"]) },
        tokenizer(),
        gpu(),
    )
    .unwrap();
    assert!(
        controller.wants(&site(39, true, (64, 64), Place::Down))
            && !controller.wants(&site(40, true, (16, 16), Place::Up))
    );
    assert!(
        controller.wants(&site(24, false, (32, 32), Place::Up))
            && !controller.wants(&site(25, false, (32, 32), Place::Up))
    );
    assert!(!controller.wants(&site(0, false, (64, 64), Place::Down)), "64x64 self maps stay fused");
    let blend = EditSpec { blend_words: vec!["red".into()], ..appearance(&["a green cube on a white table"]) };
    let blend = EditController::new(&blend, tokenizer(), gpu()).unwrap();
    assert!(blend.wants(&site(45, true, (16, 16), Place::Up)) && !blend.wants(&site(45, true, (8, 8), Place::Mid)));
    assert!(!blend.wants(&site(45, true, (64, 64), Place::Down)));
    let dd = EditController::new(&structure([0.5, 0.7, 0.7, 0.9], vec![2]), tokenizer(), gpu()).unwrap();
    assert!(dd.wants(&site(9, true, (64, 64), Place::Down)) && dd.wants(&site(0, true, (8, 8), Place::Mid)));
    assert!(!dd.wants(&site(10, true, (16, 16), Place::Up)) && !dd.wants(&site(0, false, (16, 16), Place::Up)));
}

#[test]
fn the_identity_edit_reproduces_the_source_rows_exactly() {
    let spec = EditSpec { cross_steps: 1.0, self_steps: 1.0, ..appearance(&[SOURCE]) };
    let mut controller = EditController::new(&spec, tokenizer(), gpu()).unwrap();
    for (cross, lk) in [(true, 77), (false, 12)] {
        let (b, h, lq) = (4, 2, 12);
        let values: Vec<f32> = (0..b * h * lq * lk).map(|i| ((i * 7919) % 1000) as f32 / 997.0).collect();
        let mut probs = Tensor::from_f32(gpu(), &values, [b, h, lq, lk]).unwrap();
        let s = Site { res: (3, 4), ..site(49, cross, (3, 4), Place::Up) };
        assert!(controller.wants(&s));
        controller.edit(&s, &mut probs).unwrap();
        let got = probs.to_vec_f32().unwrap();
        let plane = h * lq * lk;
        assert_eq!(got[..3 * plane], values[..3 * plane], "cross {cross}: other rows untouched");
        assert_eq!(got[3 * plane..], values[2 * plane..3 * plane], "cross {cross}: target = source");
    }
}

#[test]
fn invalid_settings_are_typed_errors_naming_the_value() {
    let cases: Vec<(EditSpec, &str)> = vec![
        (structure([-0.1, 0.5, 0.0, 1.0], vec![2]), "x0 = -0.1"),
        (structure([0.2, 1.5, 0.0, 1.0], vec![2]), "x1 = 1.5"),
        (structure([0.5, 0.5, 0.0, 1.0], vec![2]), "x edges 0.5 and 0.5"),
        (structure([0.1, 0.5, 0.9, 0.2], vec![2]), "y edges 0.9 and 0.2"),
        (structure([f32::NAN, 0.5, 0.0, 1.0], vec![2]), "box edge x0 is NaN"),
        (structure([0.1, 0.5, 0.0, 1.0], vec![2, 77]), "token index 77"),
        (
            EditSpec { reweight: vec![("nothing".into(), 3.0)], ..appearance(&["a green cube on a white table"]) },
            "\"nothing\"",
        ),
        (
            EditSpec { reweight: vec![("green".into(), f32::NAN)], ..appearance(&["a green cube on a white table"]) },
            "NaN",
        ),
        (EditSpec { cross_steps: f32::NAN, ..appearance(&[SOURCE]) }, "cross_steps is NaN"),
        (EditSpec { self_steps: 1.5, ..appearance(&[SOURCE]) }, "self_steps = 1.5"),
        (EditSpec { blend_words: vec!["dog".into()], ..appearance(&[SOURCE]) }, "\"dog\""),
        (
            EditSpec { reweight: vec![("red".into(), 2.0)], ..structure([0.1, 0.5, 0.0, 1.0], vec![2]) },
            "reweight has no effect",
        ),
        (
            EditSpec { blend_words: vec!["red".into()], ..structure([0.1, 0.5, 0.0, 1.0], vec![2]) },
            "blend words has no effect",
        ),
        (appearance(&[]), "no target prompt"),
    ];
    for (spec, needle) in cases {
        let message = error_of(&spec).to_string();
        assert!(message.contains(needle), "{message:?} should name {needle:?}");
    }
    let mut weaken = structure([0.1, 0.5, 0.0, 1.0], vec![2]);
    weaken.directed.as_mut().unwrap().weaken = f32::INFINITY;
    assert!(matches!(error_of(&weaken), DiffusionError::NotFinite { .. }));
    let unknown = error_of(&EditSpec {
        reweight: vec![("nothing".into(), 3.0)],
        ..appearance(&["a green cube on a white table"])
    });
    assert!(unknown.to_string().contains("\"green\", \"cube\""), "{unknown}: lists the prompt's words");
}

#[test]
fn local_blend_without_any_cross_maps_is_an_error() {
    let spec = EditSpec { blend_words: vec!["red".into()], ..appearance(&["a green cube on a white table"]) };
    let mut controller = EditController::new(&spec, tokenizer(), gpu()).unwrap();
    let mut latents = Tensor::zeros(gpu(), [2, 4, 64, 64], lfvoid::DType::F32).unwrap();
    controller.end_step(0, &mut latents).unwrap();
    let message = controller.end_step(10, &mut latents).unwrap_err().to_string();
    assert!(message.contains("no cross-attention maps") && message.contains("drop the blend words"), "{message}");
}

/// Rows `a` and `b` of a [B, ...] tensor's values.
fn rows(values: &[f32], batch: usize, a: usize, b: usize) -> (&[f32], &[f32]) {
    let n = values.len() / batch;
    (&values[a * n..(a + 1) * n], &values[b * n..(b + 1) * n])
}

#[test]
fn an_identity_edit_on_the_tiny_unet_gives_the_target_the_source_output_exactly() {
    let golden = Golden::read("tiny-a");
    let (sample_dims, sample) = golden.values("unet.sample");
    let (context_dims, context) = golden.values("unet.encoder_hidden_states");
    let (per_sample, per_context) = (sample.len() / sample_dims[0], context.len() / context_dims[0]);
    // CFG batch [uncond src, uncond tgt, cond src, cond tgt]: both branches start from the same latents.
    let latents: Vec<f32> = (0..4).flat_map(|_| sample[..per_sample].iter().copied()).collect();
    let contexts: Vec<f32> =
        [0, 0, 1, 1].iter().flat_map(|&r| context[r * per_context..(r + 1) * per_context].iter().copied()).collect();
    let x = Tensor::from_f32(gpu(), &latents, [4, sample_dims[1], sample_dims[2], sample_dims[3]]).unwrap();
    let c = Tensor::from_f32(gpu(), &contexts, [4, context_dims[1], context_dims[2]]).unwrap();
    let spec = EditSpec { cross_steps: 1.0, self_steps: 1.0, num_steps: 10, ..appearance(&[SOURCE]) };
    let mut controller = EditController::new(&spec, tokenizer(), gpu()).unwrap();
    let mut hook = lfvoid::diffusion::control::AttentionHook::new(Some(&mut controller), 3, 10, 2);
    let out = diffusion_fixture::model("tiny-a").unet().forward(&x, &[501.0; 4], &c, &mut hook).unwrap();
    let out = out.to_vec_f32().unwrap();
    let (source, target) = rows(&out, 4, 2, 3);
    // Every edited map is a copy of the source's; a token reading any other token's map, or an
    // inexact copy, would make the rows differ.
    assert_eq!(source, target, "conditional target = conditional source");
    let (source, target) = rows(&out, 4, 0, 1);
    assert_eq!(source, target, "unconditional rows are left alone and agree");
    let plain = diffusion_fixture::model("tiny-a")
        .unet()
        .forward(&x, &[501.0; 4], &c, &mut lfvoid::diffusion::control::AttentionHook::none())
        .unwrap()
        .to_vec_f32()
        .unwrap();
    // The edited run materialises the probabilities where the plain run fuses them: f32 rounding only.
    let error = relative_max_error(&out, &plain);
    println!("identity edit vs plain U-Net: relative max error {error:.2e}");
    assert!(error <= 1e-4, "{error:.2e}");
}
