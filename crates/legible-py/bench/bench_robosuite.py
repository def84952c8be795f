"""robosuite's Lift from Python: steps per second of ``env.step`` and the time of a soft
``env.reset()``, the peer of bench_steps.py (issue 32). Protocol: bench_common.py.

Lift, one Panda, OSC_POSITION arm control (3 position deltas) + the GRIP gripper (1): a 4-D
action, as the two-block task's; control at 20 Hz, horizon 400, no renderer, no cameras, sparse
reward, ``ignore_done=False`` (an episode ends at the horizon), ``hard_reset=False`` (reset
restores the loaded model's state instead of rebuilding it: the soft reset).

Run in a venv with robosuite 1.5.2 and mujoco 3.3.7 (MuJoCo 4.2 breaks ``suite.make("Lift")``):
    python bench_robosuite.py --out robosuite.json
"""

from __future__ import annotations

import logging
import time
from typing import Any, Dict

import numpy as np

import bench_common as bc

HORIZON = 400
CONTROL_FREQ = 20


def osc_position_config() -> Dict[str, Any]:
    """Panda's default composite controller (BASIC; its right arm is OSC_POSE, 6-D, in 1.5.2)
    with the arm part replaced by robosuite's default OSC_POSITION part config, keeping the
    GRIP gripper. (Changing only ``type`` would keep OSC_POSE's 6-D ``output_max``/``output_min``.)
    """
    from robosuite.controllers import load_composite_controller_config, load_part_controller_config

    config = load_composite_controller_config(robot="Panda")
    arm = load_part_controller_config(default_controller="OSC_POSITION")
    arm["gripper"] = config["body_parts"]["right"]["gripper"]
    config["body_parts"]["right"] = arm
    return config


def main() -> None:
    args = bc.parser(__doc__.splitlines()[0]).parse_args()
    assert args.steps > 0 and args.repeats > 0 and args.resets > 0

    import mujoco
    import robosuite as suite
    from robosuite.utils.log_utils import ROBOSUITE_DEFAULT_LOGGER

    ROBOSUITE_DEFAULT_LOGGER.setLevel(logging.ERROR)  # the macros/robosuite_models notices
    record = bc.provenance("robosuite")
    record["versions"] = {"robosuite": suite.__version__, "mujoco": mujoco.__version__}

    controller = osc_position_config()
    env = suite.make(
        "Lift",
        robots="Panda",
        controller_configs=controller,
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        reward_shaping=False,
        control_freq=CONTROL_FREQ,
        horizon=HORIZON,
        ignore_done=False,
        hard_reset=False,
        seed=args.seed,
    )
    arm = env.robots[0].part_controllers["right"]
    low, high = env.action_spec
    # 3 position deltas + 1 gripper command, nothing else.
    assert env.action_dim == 4 and low.shape == (4,), (env.action_dim, low.shape)
    assert arm.name == "OSC_POSITION" and arm.control_dim == 3, (arm.name, arm.control_dim)
    assert np.all(low == -1.0) and np.all(high == 1.0), (low, high)
    record["env"] = {
        "name": "Lift",
        "robots": "Panda",
        "control_freq": CONTROL_FREQ,
        "horizon": HORIZON,
        "ignore_done": False,
        "hard_reset": False,
        "reward_shaping": False,
        "use_camera_obs": False,
        "has_renderer": False,
        "has_offscreen_renderer": False,
        "lite_physics": getattr(env, "lite_physics", None),
        "action_dim": int(env.action_dim),
        "arm_controller": arm.name,
        "arm_control_dim": int(arm.control_dim),
    }
    record["controller"] = controller

    acts = bc.actions(args.seed, args.steps, (4,))
    env.reset()
    for a in acts[: args.warmup]:
        _, _, done, _ = env.step(a)
        if done:
            env.reset()

    steps_per_s, reset_ms, episodes = [], [], []
    clock = time.perf_counter
    for _ in range(args.repeats):
        env.reset()  # every pass starts an episode, as in bench_steps.py
        total, resets, i, n = 0.0, 0, 0, args.steps
        done = False
        while i < n:
            t0 = clock()
            while i < n:
                _, _, done, _ = env.step(acts[i])
                i += 1
                if done:
                    break
            total += clock() - t0
            if done and i < n:
                env.reset()
                resets += 1
        steps_per_s.append(n / total)
        episodes.append(resets + 1)
        reset_ms.append(1e3 * bc.time_resets(env.reset, args.resets))
    env.close()

    record["protocol"] = bc.protocol(args)
    record["repeats"] = {
        "steps_per_s": steps_per_s,
        "reset_ms": reset_ms,
        "episodes": episodes,
    }
    record["median"] = {"steps_per_s": bc.median(steps_per_s), "reset_ms": bc.median(reset_ms)}
    bc.finish(record, args.out)


if __name__ == "__main__":
    main()
