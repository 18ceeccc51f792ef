//! The jobs behind `lfvoid env render|collect|rollout`: what they write, and that collect resumes.

mod common;

use common::scratch_dir;
use lfvoid_envs::gpu::headless_device;
use lfvoid_envs::output::{collect, render_image, rollout, CollectRequest, RenderRequest, RolloutRequest};
use lfvoid_envs::policy::PolicyKind;
use lfvoid_envs::{ActionMode, TaskKind};

fn png_size(path: &std::path::Path) -> (u32, u32) {
    image::image_dimensions(path).unwrap()
}

#[test]
fn render_writes_a_png_of_the_requested_size_for_every_task() {
    let (device, queue) = headless_device().unwrap();
    let dir = scratch_dir("render");
    for task in TaskKind::ALL {
        for goal in [false, true] {
            let out = dir.join(format!("{task}-{goal}.png"));
            let request = RenderRequest { task, seed: 1, size: 48, goal, camera: None, out: out.clone() };
            render_image(&request, &device, &queue).unwrap();
            assert_eq!(png_size(&out), (48, 48));
        }
    }
    let too_big = RenderRequest {
        task: TaskKind::Push,
        seed: 0,
        size: 1 << 20,
        goal: false,
        camera: None,
        out: dir.join("x.png"),
    };
    assert!(render_image(&too_big, &device, &queue).is_err());
    assert!(!dir.join("x.png").exists());
}

#[test]
fn collect_writes_an_image_and_a_state_per_index_and_resumes() {
    let (device, queue) = headless_device().unwrap();
    let dir = scratch_dir("collect");
    let request =
        CollectRequest { task: TaskKind::Wipe, count: 3, size: 32, out: dir.clone(), first_seed: 10, camera: None };
    let first = collect(&request, &device, &queue).unwrap();
    assert_eq!((first.written, first.kept), (3, 0));
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("wipe_00001.json")).unwrap()).unwrap();
    assert_eq!(state["image"], "wipe_00001.png");
    assert_eq!(state["state"]["seed"], 11);
    assert_eq!(state["state"]["objects"]["markers"].as_array().unwrap().len(), 100);
    let kept_png = std::fs::read(dir.join("wipe_00000.png")).unwrap();

    std::fs::remove_file(dir.join("wipe_00002.png")).unwrap();
    let again = collect(&CollectRequest { count: 4, ..request }, &device, &queue).unwrap();
    assert_eq!((again.written, again.kept), (2, 2));
    assert_eq!(std::fs::read(dir.join("wipe_00000.png")).unwrap(), kept_png);
    for i in 0..4 {
        assert_eq!(png_size(&dir.join(format!("wipe_{i:05}.png"))), (32, 32));
    }
    let leftovers =
        std::fs::read_dir(&dir).unwrap().filter(|e| e.as_ref().unwrap().path().extension() == Some("tmp".as_ref()));
    assert_eq!(leftovers.count(), 0);
}

#[test]
fn rollout_writes_a_gif_per_episode_its_frames_and_metrics() {
    let (device, queue) = headless_device().unwrap();
    let dir = scratch_dir("rollout");
    let request = RolloutRequest {
        task: TaskKind::Led,
        policy: PolicyKind::Scripted,
        episodes: 2,
        out: dir.clone(),
        size: 32,
        first_seed: 0,
        camera: None,
        action: ActionMode::default(),
        frames: Some(dir.join("frames")),
    };
    let summary = rollout(&request, &device, &queue).unwrap();
    assert_eq!(summary.success_rate, 1.0);
    for k in 0..2 {
        let gif = std::fs::File::open(dir.join(format!("episode_{k:03}.gif"))).unwrap();
        let mut decoder = gif::DecodeOptions::new().read_info(gif).unwrap();
        let mut frames = 0;
        while decoder.read_next_frame().unwrap().is_some() {
            frames += 1;
        }
        // The reset frame plus one per step taken, in the GIF and as PNGs in the frames folder.
        assert_eq!(frames, summary.episodes[k].steps + 1);
        let pngs = std::fs::read_dir(dir.join("frames").join(format!("episode_{k:03}"))).unwrap().count() as u32;
        assert_eq!(pngs, frames);
        let first = dir.join("frames").join(format!("episode_{k:03}")).join("frame_0000.png");
        assert_eq!(png_size(&first), (32, 32));
    }
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["episodes"].as_array().unwrap().len(), 2);
}
