"""Times robosuite's Wipe task (Panda, 20 Hz control) with an 84x84 agentview camera and without
one: the reference that benches/envs.rs is compared against. Random actions; episodes that end
are reset inside the timed loop, as lfvoid-envs' VecEnv does. With --episodes N it also plays N
episodes of uniform random actions (horizon 500, as lfvoid-envs' Wipe) and reports the markers
wiped and the episode lengths, the reference for envs/tests/difficulty.rs; with --force-episodes N
it plays N episodes of a scripted wiper and prints the histogram of its pad-table contact force,
the reference for the histogram envs/tests/scripted.rs prints.

Setup and use: see README-robosuite.md. Prints one line per mode, "wipe <mode>: <steps/s>", and
with --episodes one line per episode and a summary line.
"""

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import robosuite  # noqa: E402


def make_env(camera: bool, horizon: int = 1000):
    """A Wipe env of `horizon` steps; with `camera`, every step also renders an 84x84 agentview image."""
    return robosuite.make(
        "Wipe",
        robots="Panda",
        has_renderer=False,
        has_offscreen_renderer=camera,
        use_camera_obs=camera,
        camera_names="agentview",
        camera_heights=84,
        camera_widths=84,
        control_freq=20,
        horizon=horizon,
        reward_shaping=True,
    )


def steps_per_second(camera: bool, steps: int, warmup: int, seed: int) -> float:
    """Env steps per second over `steps` timed steps after `warmup` untimed ones."""
    env = make_env(camera)
    rng = np.random.default_rng(seed)
    low, high = env.action_spec
    env.reset()

    def run(count: int) -> None:
        for _ in range(count):
            _, _, done, _ = env.step(rng.uniform(low, high))
            if done:
                env.reset()

    run(warmup)
    start = time.perf_counter()
    run(steps)
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def random_episodes(episodes: int, horizon: int, seed: int) -> None:
    """Plays `episodes` episodes of uniform random actions; prints markers wiped and lengths."""
    env = make_env(camera=False, horizon=horizon)
    rng = np.random.default_rng(seed)
    low, high = env.action_spec
    wiped, lengths = [], []
    for episode in range(episodes):
        env.reset()
        steps, done = 0, False
        while not done:
            _, _, done, _ = env.step(rng.uniform(low, high))
            steps += 1
        wiped.append(len(env.wiped_markers))
        lengths.append(steps)
        print(f"wipe random episode {episode}: {wiped[-1]} markers wiped in {steps} steps", flush=True)
    env.close()
    print(
        f"wipe random: {np.mean(wiped):.2f} markers wiped per episode, episodes of "
        f"{min(lengths)}-{max(lengths)} steps (mean {np.mean(lengths):.1f}) over {episodes} episodes",
        flush=True,
    )


# Edges of the pressing-force histogram, newtons: bins (0, 1], (1, 10], (10, 30], (30, 60], > 60,
# as envs/tests/scripted.rs reports lfvoid-envs' scripted wiper.
FORCE_EDGES = [0.0, 1.0, 10.0, 30.0, 60.0, float("inf")]
# The scripted wiper's targets, as lfvoid-envs' scripted Wipe policy sets them: the pad commanded
# 1.5 cm below the table top within 15 cm of the nearest remaining marker, 3 cm above it further
# away, each action component clipped to 0.6; the hand's orientation is held (zero rotation).
PRESS_DEPTH, TRAVEL_HEIGHT, NEAR, SPEED = -0.015, 0.03, 0.15, 0.6


def scripted_force_histogram(episodes: int, horizon: int) -> None:
    """Plays `episodes` episodes of a scripted wiper (press the pad onto the table, sweep to the
    nearest remaining marker) and prints the histogram of the end-effector force robosuite's
    reward reads (the norm of the arm's recent force reading) over the steps the pad touches the
    table."""
    env = make_env(camera=False, horizon=horizon)
    counts = [0] * (len(FORCE_EDGES) - 1)
    wiped, lengths = [], []
    for episode in range(episodes):
        obs = env.reset()
        pad = env.robots[0].gripper["right"]
        markers = env.model.mujoco_arena.markers
        steps, done = 0, False
        while not done:
            remaining = [m for m in markers if m not in env.wiped_markers]
            eef = obs["robot0_eef_pos"]
            action = np.zeros(6)
            if remaining:
                spots = np.array([env.sim.data.body_xpos[env.sim.model.body_name2id(m.root_body)] for m in remaining])
                nearest = spots[np.argmin(np.linalg.norm(spots[:, :2] - eef[:2], axis=1))]
                near = np.linalg.norm(nearest[:2] - eef[:2]) < NEAR
                target = np.array([nearest[0], nearest[1], nearest[2] + (PRESS_DEPTH if near else TRAVEL_HEIGHT)])
                action[:3] = np.clip((target - eef) / 0.05, -SPEED, SPEED)
            obs, _, done, _ = env.step(action)
            steps += 1
            if env.check_contact(pad):
                force = max(
                    np.linalg.norm(np.array(env.robots[0].recent_ee_forcetorques[arm].current[:3]))
                    for arm in env.robots[0].arms
                )
                if force > 0.0:
                    bin_index = next(i for i in range(len(counts)) if FORCE_EDGES[i] < force <= FORCE_EDGES[i + 1])
                    counts[bin_index] += 1
        wiped.append(len(env.wiped_markers))
        lengths.append(steps)
        print(f"wipe scripted episode {episode}: {wiped[-1]} markers wiped in {steps} steps", flush=True)
    env.close()
    total = sum(counts)
    labels = ["(0,1]", "(1,10]", "(10,30]", "(30,60]", ">60"]
    bins = ", ".join(f"{label} {count}" for label, count in zip(labels, counts))
    inside = sum(counts[1:4])
    print(
        f"wipe scripted: {np.mean(wiped):.1f} markers wiped per episode (mean {np.mean(lengths):.1f} steps); "
        f"pad-table contact force over {total} contact steps, N: {bins}; "
        f"{100.0 * inside / max(total, 1):.0f}% in (1, 60]",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="timed steps per mode (default 300)")
    parser.add_argument("--warmup", type=int, default=20, help="untimed steps first (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="action sampler seed (default 0)")
    parser.add_argument("--no-camera-only", action="store_true", help="skip the camera run (no offscreen GL)")
    parser.add_argument("--episodes", type=int, default=0, help="random-policy episodes to play (default 0: none)")
    parser.add_argument("--horizon", type=int, default=500, help="horizon of those episodes (default 500)")
    parser.add_argument("--no-timing", action="store_true", help="only play the random or scripted episodes")
    parser.add_argument(
        "--force-episodes", type=int, default=0, help="scripted-wiper episodes for the force histogram (default 0)"
    )
    args = parser.parse_args()
    if args.episodes:
        random_episodes(args.episodes, args.horizon, args.seed)
    if args.force_episodes:
        scripted_force_histogram(args.force_episodes, args.horizon)
    if args.no_timing:
        return
    modes = [False] if args.no_camera_only else [True, False]
    for camera in modes:
        rate = steps_per_second(camera, args.steps, args.warmup, args.seed)
        label = "84x84 camera" if camera else "no camera"
        print(f"wipe {label}: {rate:.1f} steps/s (MUJOCO_GL={os.environ['MUJOCO_GL']})", flush=True)


if __name__ == "__main__":
    main()
