"""Plausible wrong answers to notebook 03's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "03-world-to-pixel": [
        # swapped: (col, row)
        """import math
def world_to_pixel(x, y):
    return int(math.floor((x - 0.25) / 0.003125)), int(math.floor((y + 0.5) / 0.003125))
""",
        # rounded to the nearest index instead of the floor
        """def world_to_pixel(x, y):
    return int(round((y + 0.5) / 0.003125)), int(round((x - 0.25) / 0.003125))
""",
        # int() truncates toward zero: wrong left of and above the image
        """def world_to_pixel(x, y):
    return int((y + 0.5) / 0.003125), int((x - 0.25) / 0.003125)
""",
    ],
    "03-pixel-to-world": [
        # the pixel's corner, not its centre
        """def pixel_to_world(row, col):
    return 0.25 + col * 0.003125, -0.5 + row * 0.003125
""",
        # swapped: the row read as x
        """def pixel_to_world(row, col):
    return 0.25 + (row + 0.5) * 0.003125, -0.5 + (col + 0.5) * 0.003125
""",
    ],
    "03-grasp-limit": [
        # the tip's radius forgotten: only the square itself
        """import math
def tip_touches_block(offset, angle, half_side=0.02, tip_radius=0.0015):
    return max(abs(offset * math.cos(angle)), abs(offset * math.sin(angle))) <= half_side
""",
        # a disc of radius h + r instead of the rounded square
        """def tip_touches_block(offset, angle, half_side=0.02, tip_radius=0.0015):
    return abs(offset) <= half_side + tip_radius
""",
        # the square grown by r with sharp corners
        """import math
def tip_touches_block(offset, angle, half_side=0.02, tip_radius=0.0015):
    return max(abs(offset * math.cos(angle)), abs(offset * math.sin(angle))) <= half_side + tip_radius
""",
    ],
    "03-distractors": [
        # every body that is not a task object counted as a distractor (table, tool, stand too)
        """import math
import uanb.sim as sim
def distractor_report(seed):
    with sim.make("stack-block-pyramid-seq-seen-colors", render=False) as env:
        env.reset(seed=seed)
        plain = {k: env.world.xy_yaw(b)[:2] for k, b in env.world.bodies.items() if b.role == "object"}
    with sim.make("stack-block-pyramid-seq-seen-colors-diff-sizes", render=False) as env:
        env.reset(seed=seed)
        bodies = env.world.bodies
        shift = max(math.dist(xy, env.world.xy_yaw(bodies[k])[:2]) for k, xy in plain.items())
        others = [b for b in bodies.values() if b.role != "object"]
        cube = next(b for b in bodies.values() if b.role == "distractor")
        x, y, _ = env.world.xy_yaw(cube)
        info = env.step({"pick": (x, y, 0.0), "place": (0.5, 0.0, 0.0)})[-1]
    return {"n_distractors": len(others), "max_shift": shift, "outcome": info["outcome"]}
""",
        # the pick sent to the first object of the scene (a task block), not to a distractor
        """import math
import uanb.sim as sim
def distractor_report(seed):
    with sim.make("stack-block-pyramid-seq-seen-colors", render=False) as env:
        env.reset(seed=seed)
        plain = {k: env.world.xy_yaw(b)[:2] for k, b in env.world.bodies.items() if b.role == "object"}
    with sim.make("stack-block-pyramid-seq-seen-colors-diff-sizes", render=False) as env:
        env.reset(seed=seed)
        bodies = env.world.bodies
        shift = max(math.dist(xy, env.world.xy_yaw(bodies[k])[:2]) for k, xy in plain.items())
        n = sum(b.role == "distractor" for b in bodies.values())
        x, y, _ = env.world.xy_yaw(bodies[min(plain)])
        info = env.step({"pick": (x, y, 0.0), "place": (0.5, 0.0, 0.0)})[-1]
    return {"n_distractors": n, "max_shift": shift, "outcome": info["outcome"]}
""",
    ],
}
