"""The disturbance observer's time constant on a hardware level (docs/model.md §6.9).

For each law, ``estimator.observer_tau_s`` in a list, and the law without an estimate
(``none``) beside it, on validation seeds 1000-(1000 + N - 1) of a level with zero residual;
prints per cell the terminations and, over the survivors, the mean over episodes of the
position RMSE (norm of x, y, z) and of the joint RMSE (norm of q1, q2) on ``[t_a, T]``
(``info["eps1"]``, every agent step). docs/model.md §6.9 quotes its output:

    python scripts/observer_tau.py realistic pd,geometric 0.02,0.05,0.2 10
"""

from __future__ import annotations

import sys

import numpy as np

import uam_gym
from uam_gym._config import t_a
from uam_gym.envs.sb3 import UAMSB3VecEnv

STEPS = 4000  # 40 s at the agent period of 10 ms
PERIOD = 0.01


def cell(level: str, law: str, estimator: str, tau: float, n: int) -> str:
    sc = uam_gym.default_scenario(level)
    sc["estimator"]["observer_tau_s"] = tau
    v = UAMSB3VecEnv(uam_gym.RESIDUAL_ID, num_envs=n, seed=1000, scenario=sc,
                     estimator=estimator, controller=law)
    v.reset()
    from_step = round(t_a(level) / PERIOD)
    alive, done = np.ones(n, bool), np.zeros(n, bool)
    sq_p, sq_q, cnt = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(STEPS):
        _, _, d, infos = v.step(np.zeros((n, 8), np.float32))
        for k in range(n):
            if done[k]:
                continue
            if d[k]:
                done[k] = True
                alive[k] = bool(infos[k].get("TimeLimit.truncated", False))
                continue
            if i >= from_step:
                e = np.asarray(infos[k]["eps1"])
                sq_p[k] += e[:3] @ e[:3]
                sq_q[k] += e[6:] @ e[6:]
                cnt[k] += 1
        if done.all():
            break
    v.close()
    c = np.maximum(cnt[alive], 1)
    pos = np.sqrt(sq_p[alive] / c) * 100
    q = np.sqrt(sq_q[alive] / c)
    stats = (f"pos RMSE {pos.mean():.2f} cm, joint RMSE {q.mean():.4f} rad" if alive.any()
             else "no survivor")
    name = f"{law}:{estimator}" + (f" observer_tau_s={tau:g}" if estimator == "observer" else "")
    return f"{level} {name}: terminated {(~alive).sum()}/{n}, {stats}"


def main(argv: list[str]) -> None:
    level, laws, taus = argv[0], argv[1].split(","), [float(x) for x in argv[2].split(",")]
    n = int(argv[3]) if len(argv) > 3 else 10
    for law in laws:
        print(cell(level, law, "none", taus[0], n), flush=True)
        for tau in taus:
            print(cell(level, law, "observer", tau, n), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
