"""Does K-FRI help a law on a hardware level once its output is low-passed and its gain cut?

A grid of ``estimator.output_tau_s`` (docs/model.md §6.8) x a scale of ``Gamma``, for each
law with K-FRI, on validation seeds 1000-1019 of a level, zero residual; prints per cell
the terminations, the median time lasted and the median position RMSE of the survivors over
``[3 s, T]`` (``info["eps1"]``). docs/suite.md quotes its output for ``realistic``:

    python scripts/estimator_filter.py realistic pd,geometric 0,0.02,0.1,0.5 1,0.1,0.01
"""

from __future__ import annotations

import itertools
import sys

import numpy as np

import uam_gym
from uam_gym.envs.sb3 import UAMSB3VecEnv

N = 20
STEPS = 4000  # 40 s at the agent period of 10 ms
T_A_STEPS = 300


def cell(level: str, law: str, tau: float, g: float) -> str:
    sc = uam_gym.default_scenario(level)
    sc["estimator"]["output_tau_s"] = tau
    sc["estimator"]["gamma"] = [x * g for x in sc["estimator"]["gamma"]]
    v = UAMSB3VecEnv(uam_gym.RESIDUAL_ID, num_envs=N, seed=1000, scenario=sc,
                     estimator="kfri", controller=law)
    v.reset()
    alive, done = np.ones(N, bool), np.zeros(N, bool)
    t_end, sq, cnt = np.full(N, 40.0), np.zeros(N), np.zeros(N)
    for i in range(STEPS):
        _, _, d, infos = v.step(np.zeros((N, 8), np.float32))
        for k in range(N):
            if done[k]:
                continue
            if d[k]:
                done[k] = True
                if not infos[k].get("TimeLimit.truncated", False):
                    alive[k], t_end[k] = False, (i + 1) * 0.01
                continue
            if i >= T_A_STEPS:
                e = np.asarray(infos[k]["eps1"][:3])
                sq[k] += e @ e
                cnt[k] += 1
        if done.all():
            break
    v.close()
    rmse = np.sqrt(sq[alive] / np.maximum(cnt[alive], 1)) * 100
    pos = f"{np.median(rmse):.1f} cm" if alive.any() else "-"
    return (f"{level} {law}:kfri output_tau_s={tau:g} Gamma x{g:g}: terminated "
            f"{(~alive).sum()}/{N}, median lasted {np.median(t_end):.2f} s, pos RMSE "
            f"(survivors, median) {pos}")


def main(argv: list[str]) -> None:
    level, laws, taus, gammas = argv[0], argv[1].split(","), argv[2], argv[3]
    for law, tau, g in itertools.product(laws, map(float, taus.split(",")),
                                         map(float, gammas.split(","))):
        print(cell(level, law, tau, g), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
