#!/usr/bin/env python3
"""A kinematic approximation of the bridging task (DESIGN §3), to explain reference numbers.

Setpoints jump by δ·a each decision step (no dynamics, no safety filter); targets move along legs
between waypoints and pause on arrival, as in `task/src/targets.rs`. The one switch is how the
T1–T2 distance band (2·r_comm, (N+1)·r_comm] is kept:

  --band every-step  at every decision step, as swarmbridge's task does (and DESIGN §3 asks);
  --band at-picks    only between the two waypoints when one is picked, so targets may pass
                     within radio range of each other on the way (a direct T1–T2 link, no agent
                     needed, counts as a path); the Rust task's `target_band_kept = "at-picks"`.

It prints, per policy (random, slot heuristic), the coverage (% of decision steps with a T1–T2
path), the share of steps with a direct T1–T2 link, the coverage of the other steps (paths that
need agents) and the mean T1–T2 distance.
Standard library only; `python3 scripts/kinematic.py --band at-picks --episodes 300`.
"""

import argparse
import math
import random

R = 0.2  # r_comm
DELTA = 0.06  # action step δ
SPEED = 0.02  # target speed per decision step
PAUSE = 5  # decision steps a target waits on arrival
STEPS = 100  # decision steps per episode
SAMPLES = 1000  # candidates per pick before the target stays put


def dist(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


def linked(agents, targets):
    """Whether the radio graph (edge iff distance <= R) has a T1–T2 path."""
    entities = [targets[0], *agents, targets[1]]
    seen, stack = {0}, [0]
    while stack:
        i = stack.pop()
        for j, e in enumerate(entities):
            if j not in seen and dist(entities[i], e) <= R:
                seen.add(j)
                stack.append(j)
    return len(entities) - 1 in seen


class Leg:
    def __init__(self, origin, waypoint):
        self.origin, self.waypoint, self.step = origin, waypoint, 0
        self.arrival = math.ceil(dist(origin, waypoint) / SPEED)

    def at(self, step):
        d = dist(self.origin, self.waypoint)
        if step >= self.arrival or d == 0.0:
            return self.waypoint
        f = step * SPEED / d
        return tuple(o + f * (w - o) for o, w in zip(self.origin, self.waypoint))


def episode(rng, policy, n, band):
    low, high = 2 * R, (n + 1) * R
    in_band = lambda p, q: low < dist(p, q) <= high
    clear = lambda p, agents: all(dist(p, a) > R for a in agents)
    uniform = lambda: (rng.random(), rng.random())
    agents = [uniform() for _ in range(n)]
    while True:
        t1, t2 = uniform(), uniform()
        if in_band(t1, t2) and clear(t1, agents) and clear(t2, agents):
            break
    legs = [Leg(t1, t1), Leg(t2, t2)]

    def keeps(leg, other):
        if band == "at-picks":
            return in_band(leg.waypoint, other.waypoint)
        horizon = max(leg.arrival, other.arrival - other.step)
        return all(in_band(leg.at(t), other.at(other.step + t)) for t in range(horizon + 1))

    def pick(k):
        here, other = legs[k].waypoint, legs[1 - k]
        for _ in range(SAMPLES):
            w = uniform()
            if clear(w, agents) and keeps(Leg(here, w), other):
                legs[k] = Leg(here, w)
                return
        legs[k] = Leg(here, here)

    pick(0)
    pick(1)
    path = direct = 0
    separation = 0.0
    for _ in range(STEPS):
        targets = [leg.at(leg.step) for leg in legs]
        moves = [policy(rng, i, n, agents[i], targets) for i in range(n)]
        agents = [(x + DELTA * ax, y + DELTA * ay) for (x, y), (ax, ay) in zip(agents, moves)]
        for leg in legs:
            leg.step += 1
        for k in range(2):
            if legs[k].step >= legs[k].arrival + PAUSE:
                pick(k)
        targets = [leg.at(leg.step) for leg in legs]
        path += linked(agents, targets)
        direct += dist(*targets) <= R
        separation += dist(*targets)
    return path, direct, separation


def random_policy(rng, i, n, me, targets):
    return rng.choice((-1, 0, 1)), rng.choice((-1, 0, 1))


def slot_policy(rng, i, n, me, targets):
    f = (i + 1) / (n + 1)
    goal = [a + f * (b - a) for a, b in zip(*targets)]
    sign = lambda v: 0 if abs(v) < DELTA / 2 else (1 if v > 0 else -1)
    return sign(goal[0] - me[0]), sign(goal[1] - me[1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--band", choices=("every-step", "at-picks"), default="every-step")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--agents", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    print(f"band kept: {args.band}, N = {args.agents}, {args.episodes} episodes")
    print(f"{'policy':<8} {'coverage %':>11} {'direct T1-T2 %':>15} {'path, no direct link %':>23} {'mean |T1T2|':>12}")
    for name, policy in (("random", random_policy), ("slot", slot_policy)):
        path = direct = 0
        separation = 0.0
        for _ in range(args.episodes):
            p, d, s = episode(rng, policy, args.agents, args.band)
            path, direct, separation = path + p, direct + d, separation + s
        steps = args.episodes * STEPS
        print(
            f"{name:<8} {100 * path / steps:>11.2f} {100 * direct / steps:>15.2f}"
            f" {100 * (path - direct) / steps:>23.2f} {separation / steps:>12.3f}"
        )


if __name__ == "__main__":
    main()
