//! DrQ-v2 update parity with PyTorch (tests/fixtures/agent, written by
//! tools/reference/make_agent_golden.py): from the same initial weights, batch, shift offsets and
//! exploration noise, one update of ours gives PyTorch's losses and every updated parameter of the
//! encoder, actor, critic and target critic; and the random shift equals torch's grid_sample on the
//! same integer offsets.

use std::collections::BTreeMap;
use std::path::Path;

use lfvoid::nn::{read_tensors, HostTensor, ParamStore};
use lfvoid::rl::agent::{shift, Agent, AgentConfig, UpdateNoise};
use lfvoid::rl::batch::GpuBatch;
use lfvoid::rl::networks::NetworkConfig;
use lfvoid::rl::replay::Batch;
use lfvoid::rl::schedule::StdSchedule;
use lfvoid::{Gpu, Tensor};

/// Losses and parameters, relative to the largest magnitude of the reference tensor. The
/// reference ran in float64; ours is float32 with sums over at most a few thousand terms (the
/// trunk's 200 inputs times a batch of 8, the first convolution's 81 taps times 121 positions),
/// whose rounding stays near 1e-6 of the largest term.
const RELATIVE: f32 = 1e-4;

/// Adam's first step is lr * g / (|g| + 1e-8), about lr for most gradients. Where |g| is within a
/// few times 1e-8 (the actor's trunk biases: sums over the batch that cancel down to ~4e-7), a
/// float32 error of 1e-3 of g moves the step by up to lr * 1e-3 / 4; a step taken with the wrong
/// sign or size is off by lr or more. Biases start at zero, so that step is their whole value:
/// parameters are allowed this much beyond [`RELATIVE`].
const STEP_ABSOLUTE: f32 = 1e-3 * 1e-4;

/// The step an update made (updated minus initial), relative to the tensor's largest step: the
/// check that sees the gradients (the parameters barely move at lr 1e-4). The worst seen is 3e-4,
/// in the actor's trunk, for the near-eps gradients above; any wrong sign is 1 or more.
const STEP_RELATIVE: f32 = 1e-3;

struct Fixture {
    tensors: BTreeMap<String, HostTensor>,
    meta: serde_json::Value,
}

impl Fixture {
    fn load() -> Self {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/agent");
        let tensors = read_tensors(&dir.join("update.safetensors"), |_| true).expect("the agent fixture").tensors;
        let meta = serde_json::from_str(&std::fs::read_to_string(dir.join("update.json")).unwrap()).unwrap();
        Self { tensors, meta }
    }

    fn values(&self, name: &str) -> &[f32] {
        &self.tensors.get(name).unwrap_or_else(|| panic!("the fixture holds no `{name}`")).data
    }

    fn tensor(&self, gpu: &Gpu, name: &str) -> Tensor {
        let HostTensor { shape, data } = &self.tensors[name];
        Tensor::from_f32(gpu, data, shape.as_slice()).unwrap()
    }

    fn pixels(&self, name: &str) -> Vec<u8> {
        self.values(name).iter().map(|&v| v as u8).collect()
    }

    fn number(&self, key: &str) -> f64 {
        self.meta[key].as_f64().unwrap_or_else(|| panic!("update.json has no number `{key}`"))
    }
}

/// max |ours - want| / max |want|, after forgiving `absolute` of each difference.
fn relative_beyond(ours: &[f32], want: &[f32], absolute: f32) -> f32 {
    assert_eq!(ours.len(), want.len());
    let scale = want.iter().fold(0f32, |m, w| m.max(w.abs()));
    let error = ours.iter().zip(want).fold(0f32, |m, (o, w)| m.max((o - w).abs() - absolute));
    error.max(0.0) / scale.max(f32::MIN_POSITIVE)
}

/// max |ours - want| / max |want|.
fn relative(ours: &[f32], want: &[f32]) -> f32 {
    relative_beyond(ours, want, 0.0)
}

/// The fixture's `initial.{prefix}{key}` written into every parameter of `store`.
fn load_initial(store: &ParamStore, fixture: &Fixture, prefix: &str) {
    for name in store.names() {
        store.write(&name, fixture.values(&format!("initial.{prefix}{name}"))).unwrap();
    }
}

fn agent(gpu: &Gpu, fixture: &Fixture) -> Agent {
    let networks: NetworkConfig = serde_json::from_value(fixture.meta["networks"].clone()).unwrap();
    let mut config = AgentConfig::drq_v2(networks, 0);
    config.lr = fixture.number("lr") as f32;
    assert_eq!(config.lr, 1e-4, "STEP_ABSOLUTE is written for the fixture's lr");
    config.critic_tau = fixture.number("critic_tau") as f32;
    config.stddev = StdSchedule::Constant(fixture.number("stddev") as f32);
    config.stddev_clip = fixture.number("stddev_clip") as f32;
    config.shift_pad = fixture.number("shift_pad") as usize;
    let agent = Agent::new(gpu, config).unwrap();
    let s = &agent.stores;
    let stores = [(&s.encoder, ""), (&s.actor, ""), (&s.critic, ""), (&s.target, "target.")];
    let initial = fixture.tensors.keys().filter(|k| k.starts_with("initial.")).count();
    assert_eq!(stores.iter().map(|(store, _)| store.len()).sum::<usize>(), initial, "one fixture tensor per parameter");
    for (store, prefix) in stores {
        load_initial(store, fixture, prefix);
    }
    agent
}

#[test]
fn one_update_matches_pytorch() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let fixture = Fixture::load();
    let mut agent = agent(&gpu, &fixture);
    let obs = agent.config.networks.obs;
    let size = fixture.number("batch") as usize;
    let host = Batch {
        size,
        obs: fixture.pixels("batch.obs"),
        action: fixture.values("batch.action").to_vec(),
        reward: fixture.values("batch.reward").to_vec(),
        discount: fixture.values("batch.discount").to_vec(),
        next_obs: fixture.pixels("batch.next_obs"),
        step_weights: Vec::new(),
        step_obs: None,
    };
    let batch = GpuBatch::upload(&gpu, &host, obs, None).unwrap();
    let noise = UpdateNoise {
        obs_shift: fixture.tensor(&gpu, "noise.obs_shift"),
        next_obs_shift: fixture.tensor(&gpu, "noise.next_obs_shift"),
        critic_noise: fixture.tensor(&gpu, "noise.critic_noise"),
        actor_noise: fixture.tensor(&gpu, "noise.actor_noise"),
    };
    let metrics = agent.update(&batch, &noise, 0).unwrap();

    let want = &fixture.meta["metrics"];
    for (name, value) in [
        ("critic_loss", &metrics.critic_loss),
        ("critic_q1", &metrics.critic_q1),
        ("critic_target_q", &metrics.critic_target_q),
        ("actor_loss", &metrics.actor_loss),
    ] {
        let (ours, theirs) = (value.to_scalar().unwrap(), want[name].as_f64().unwrap() as f32);
        let error = relative(&[ours], &[theirs]);
        assert!(error <= RELATIVE, "{name}: ours {ours}, PyTorch {theirs} (relative {error:e})");
    }

    let s = &agent.stores;
    for (store, prefix) in [(&s.encoder, ""), (&s.actor, ""), (&s.critic, ""), (&s.target, "target.")] {
        for (name, param) in store.iter() {
            let ours = param.to_vec_f32().unwrap();
            let initial = fixture.values(&format!("initial.{prefix}{name}"));
            let updated = fixture.values(&format!("updated.{prefix}{name}"));
            let error = relative_beyond(&ours, updated, STEP_ABSOLUTE);
            assert!(error <= RELATIVE, "{prefix}{name}: relative error {error:e} beyond {STEP_ABSOLUTE:e}");
            let step = |after: &[f32]| after.iter().zip(initial).map(|(a, b)| a - b).collect::<Vec<_>>();
            let step_error = relative(&step(&ours), &step(updated));
            assert!(
                step_error <= STEP_RELATIVE,
                "{prefix}{name}: the update's step is off by {step_error:e} of its largest"
            );
        }
    }
}

#[test]
fn shift_matches_grid_sample() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let fixture = Fixture::load();
    let images = fixture.tensor(&gpu, "shift.images");
    let offsets = fixture.tensor(&gpu, "shift.offsets");
    let ours = shift(&images, &offsets, fixture.number("shift_pad") as usize).unwrap().to_vec_f32().unwrap();
    // Integer offsets land on pixel centres: grid_sample's weights are 0 and 1 up to the float64
    // rounding of its normalised coordinates, so the crops agree to float32 rounding of 255.
    let error = relative(&ours, fixture.values("shift.output"));
    assert!(error <= 1e-6, "relative error {error:e}");
}
