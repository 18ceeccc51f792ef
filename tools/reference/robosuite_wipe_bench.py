"""Times robosuite's Wipe task (Panda, 20 Hz control) with an 84x84 agentview camera and without
one: the reference that benches/envs.rs is compared against. Random actions; episodes that end
are reset inside the timed loop, as lfvoid-envs' VecEnv does.

Setup and use: see README-robosuite.md. Prints one line per mode, "wipe <mode>: <steps/s>".
"""

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import robosuite  # noqa: E402


def make_env(camera: bool):
    """A Wipe env; with `camera`, every step also renders an 84x84 agentview image."""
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="timed steps per mode (default 300)")
    parser.add_argument("--warmup", type=int, default=20, help="untimed steps first (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="action sampler seed (default 0)")
    parser.add_argument("--no-camera-only", action="store_true", help="skip the camera run (no offscreen GL)")
    args = parser.parse_args()
    modes = [False] if args.no_camera_only else [True, False]
    for camera in modes:
        rate = steps_per_second(camera, args.steps, args.warmup, args.seed)
        label = "84x84 camera" if camera else "no camera"
        print(f"wipe {label}: {rate:.1f} steps/s (MUJOCO_GL={os.environ['MUJOCO_GL']})", flush=True)


if __name__ == "__main__":
    main()
