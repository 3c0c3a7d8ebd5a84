"""The §4.3 oracle: a fully trained vanilla Q-learner, against the exact optimum.

Taxi: exact optimum by value iteration vs the learned oracle's best 100-episode average (the
paper reports 8.98) and the exact return of its greedy policy; the same window statistic of
the *exact optimal* policy over as many episodes is the baseline that explains why a best
window exceeds the expected return. CatchSphero: the learned oracle's catch rate within 40
steps (the study's goal: >= 90%).

Prints a report and replaces its section of ``benchmarks/RESULTS.md`` (`report.write_section`).
Run: ``.venv/bin/python benchmarks/oracle.py [--taxi-episodes N] [--no-write]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from teachermodel.envs import CATCH_SPHERO_ID, optimal_return, q_star, taxi_id, transition_table
from teachermodel.envs.qlearning import best_window_mean, evaluate, train_oracle
from teachermodel.envs.values import action_ranks

sys.path.insert(0, str(Path(__file__).parent))
import report  # noqa: E402


def start_state_agreement(env_id: str, q: np.ndarray, q_opt: np.ndarray) -> float:
    """Share of start states where the learned greedy action is optimal under ``q_opt``."""
    starts = np.flatnonzero(transition_table(env_id).initial > 0)
    _, optimal = action_ranks(q_opt)
    return float(optimal[starts, np.argmax(q[starts], axis=1)].mean())


def taxi(episodes: int, seed: int) -> list[str]:
    tid = taxi_id()
    t0 = time.perf_counter()
    q_opt = q_star(tid)
    vi_s = time.perf_counter() - t0
    exact = optimal_return(tid, q_opt)

    t0 = time.perf_counter()
    trained = train_oracle(tid, episodes, seed)
    train_s = time.perf_counter() - t0
    best = best_window_mean(trained.returns)
    first = int(np.argmax(np.convolve(trained.returns, np.ones(100), "valid") >= 100 * best))
    learned = optimal_return(tid, trained.q)
    agree = start_state_agreement(tid, trained.q, q_opt)

    t0 = time.perf_counter()
    baseline = evaluate(gym.make(tid), q_opt, episodes, seed + 1)
    roll_s = time.perf_counter() - t0
    base_best = best_window_mean(baseline.returns)
    sd = baseline.returns.std(ddof=1)
    return [
        f"### Taxi ({tid}), seed {seed}",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| exact optimum, value iteration (expected return from reset) | {exact:.4f} "
        f"({vi_s * 1e3:.0f} ms) |",
        f"| learned oracle: episodes trained (epsilon 1 -> 0 over the first half, alpha 0.5, "
        f"gamma 0.99) | {episodes} ({train_s:.0f} s, {episodes / train_s:.0f} episodes/s) |",
        f"| learned oracle: best 100-episode average (paper: 8.98) | {best:.2f} "
        f"(first reached by episodes {first + 1}-{first + 100}) |",
        f"| learned oracle: mean of its last 1000 training episodes | "
        f"{trained.returns[-1000:].mean():.3f} |",
        f"| learned oracle: exact return of its greedy policy | {learned:.4f} |",
        f"| learned oracle: greedy action optimal in start states | {100 * agree:.1f}% |",
        f"| exact optimal policy, {episodes} rollouts: mean (sd) | "
        f"{baseline.returns.mean():.3f} ({sd:.2f}) |",
        f"| exact optimal policy, {episodes} rollouts: best 100-episode average | "
        f"{base_best:.2f} ({roll_s:.0f} s) |",
        "",
        f"The expected return of the optimal policy is {exact:.2f}; one episode's return has "
        f"sd {sd:.2f}, so a 100-episode average has sd {sd / 10:.2f}, and the best of the "
        f"~{episodes} overlapping windows lies several of those above the expectation: the "
        f"optimal policy itself scores {base_best:.2f} on this statistic. The paper's 8.98 is "
        "such a best window, not a better-than-optimal policy; it grows with the number of "
        "episodes searched.",
        "",
    ]


def catch_sphero(episodes: int, seed: int, eval_episodes: int = 1000) -> list[str]:
    env = gym.make(CATCH_SPHERO_ID)
    exact = optimal_return(env, q_star(env))
    t0 = time.perf_counter()
    trained = train_oracle(CATCH_SPHERO_ID, episodes, seed)
    train_s = time.perf_counter() - t0
    result = evaluate(env, trained.q, eval_episodes, seed + 1)
    rate = result.terminated.mean()
    window30 = np.convolve(result.terminated.astype(float), np.ones(30), "valid").min() / 30
    return [
        f"### CatchSphero ({CATCH_SPHERO_ID}), seed {seed}",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| exact optimum, value iteration (expected return from reset) | {exact:.4f} |",
        f"| learned oracle: episodes trained | {episodes} ({train_s:.1f} s) |",
        f"| learned oracle: best 100-episode average | {best_window_mean(trained.returns):.2f} |",
        f"| learned oracle: exact return of its greedy policy | "
        f"{optimal_return(env, trained.q):.4f} |",
        f"| learned oracle: catch rate within 40 steps, {eval_episodes} greedy episodes "
        f"(goal >= 90%) | {100 * rate:.1f}% |",
        f"| learned oracle: worst 30-episode window catch rate (paper: 90%) | "
        f"{100 * window30:.1f}% |",
        f"| greedy episodes: mean return, mean length | {result.returns.mean():.2f}, "
        f"{result.lengths.mean():.2f} steps |",
        "",
    ]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--taxi-episodes", type=int, default=100_000)
    parser.add_argument("--catch-episodes", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args, _ = parser.parse_known_args(argv)  # under run_all, argv holds script names
    lines = [
        "A numpy tabular Q-learner over `env.step` (gymnasium "
        f"{gym.__version__}) against the exact optimum by value iteration.",
        "",
    ]
    lines += taxi(args.taxi_episodes, args.seed)
    lines += catch_sphero(args.catch_episodes, args.seed)
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        report.write_section("Oracle: Q-learning vs exact optimum", text)
        print(f"wrote its section of {report.RESULTS}")


if __name__ == "__main__":
    main(sys.argv[1:])
