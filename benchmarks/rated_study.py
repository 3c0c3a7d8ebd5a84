"""A study like real human-feedback data with three rank levels: is every chain in the main mode?

Real feedback data often rates a robot's moves on a coarse scale (bad / medium / optimal). With
three rank levels strictness, accuracy and κ trade off, and a chain started far out can settle
in a minor mode (one chain of four did, 109 nats below the others, on a real data set of 45
people).  This benchmark simulates such a study and fits it seed after seed:

- the task: ``LineWalk`` (below), a robot walking a line to a goal, three moves (back, wait,
  forward: bad, medium, optimal everywhere), 1.2 s per move plus a 0.1 s pause;
- the people: ``rated_v1`` = the bundled study's population (``models/population/study_v1.toml``)
  with the design replaced: 45 participants × 10 sessions of one of five recorded walks of a
  poorly trained robot (≈ 11 moves each, ≈ 110 per person: 27% bad, 7% medium, 66% optimal),
  every attribute as in study_v1 but frequency (F ≈ 0.88: about 90% of moves answered);
- the fits: `teachermodel.model.fit_study` with the defaults, once with the default chain starts
  (``init="median"``) and once with NumPyro's uniform starts (``init="uniform"``, how the fit
  started chains before), 4 × (``--warmup`` + ``--draws``) per seed; each fit checked by the
  ``diagnose --strict`` rules (`teachermodel.analysis.diagnostics.check`, which names a chain
  in a minor mode).

Writes the section "Three rank levels" of ``benchmarks/RESULTS.md``.

Usage::

    python benchmarks/rated_study.py [--seeds 0 1 2 3 4 5] [--inits median uniform]
                                     [--warmup 1000 --draws 1000] [--no-write]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

ENV_ID = "benchmarks/LineWalk-v0"
PARTICIPANTS = 45
BACK, WAIT, FORWARD = range(3)


class LineWalkEnv(gym.Env):
    """A robot on a line of ``length`` cells walks from cell 0 to the last one.

    Moves: back, wait, forward (−1 per move; reaching the goal ends the episode with +20;
    backing into the wall at cell 0 costs −2).  Undiscounted optimal values rank forward >
    wait > back in every cell: three distinct rank levels.  ``P`` and
    ``initial_state_distrib`` follow gymnasium's toy-text convention.
    """

    metadata = {"render_modes": []}

    def __init__(self, length: int = 6):
        self.length = int(length)
        self.observation_space = spaces.Discrete(self.length)
        self.action_space = spaces.Discrete(3)
        self.initial_state_distrib = np.eye(self.length)[0]
        self.P = {s: {a: [self._outcome(s, a)] for a in range(3)} for s in range(self.length)}
        self.state = 0

    def _outcome(self, s: int, a: int) -> tuple[float, int, float, bool]:
        if s == self.length - 1:  # the goal is absorbing (never reached from a step)
            return 1.0, s, 0.0, True
        if a == BACK and s == 0:
            return 1.0, 0, -2.0, False
        nxt = s + (a - 1)
        done = nxt == self.length - 1
        return 1.0, nxt, 19.0 if done else -1.0, done

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = 0
        return self.state, {}

    def step(self, action):
        _, self.state, reward, done = self.P[self.state][int(action)][0]
        return self.state, reward, done, False, {}


def register() -> None:
    """Register ``ENV_ID`` with gymnasium (once per process)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point=LineWalkEnv, max_episode_steps=30)


def population():
    """``rated_v1``: study_v1's people on the LineWalk design (see the module docstring)."""
    from teachermodel.study import population as populations

    base = populations.load_population()
    design = base.design.model_copy(
        update=dict(
            env_id=ENV_ID,
            train_episodes=10,
            record_epsilon=0.5,
            trajectories=5,
            min_steps=8,
            trials=10,
            catch_duration=1.2,
        )
    )
    frequency = [populations.Component(median=0.88, sd=0.5)]
    attributes = base.attributes.model_copy(update={"frequency": frequency})
    return base.model_copy(
        update={
            "design": design,
            "attributes": attributes,
            "description": "rated_v1: three rank levels",
        }
    )


def make_study(folder: Path, seed: int = 0):
    """Simulate and write the study (the same ``seed`` ⇒ the same study); returns it loaded."""
    from teachermodel.study import logs, simulate

    register()
    people = population()
    simulated = simulate.simulate_study(PARTICIPANTS, seed, people)
    simulate.write_study(folder, simulated, seed=seed, population=people, overwrite=True)
    return logs.load(folder)


def describe(study) -> str:
    """Actions, presses, rank levels and the share of actions answered."""
    actions, presses = study.actions, study.presses
    levels = np.sort(actions["rank"].unique())
    answered = presses.groupby(["participant", "session"]).size().sum() / len(actions)
    shares = actions["rank"].value_counts(normalize=True).sort_index()
    return (
        f"{len(study.participants)} participants, {len(actions):,} actions "
        f"(rank levels {', '.join(f'{x:g}' for x in levels)}: "
        f"{', '.join(f'{s:.0%}' for s in shares)}), {len(presses):,} presses "
        f"({answered:.2f} per action)"
    )


def report(rows, about, args) -> str:
    """The section's text (rows so far: it is rewritten after every fit)."""
    lines = [
        f"`rated_v1` (simulated, study seed {args.study_seed}): {about}. `fit_study` with the "
        f"defaults (population prior, default likelihood), 4 × ({args.warmup} + {args.draws}), "
        "chains started at the median of 15 prior draws each (`init median`, the default) or "
        "uniformly in [−2, 2] (`init uniform`); each fit checked by the `diagnose --strict` "
        "rules, which name a chain in a minor mode. PPC = share of participant × statistic "
        "inside the 90% posterior predictive interval (worst statistic).\n",
        "| chain starts | seed | passes | max R-hat | min bulk ESS | divergences | first problem "
        "| PPC (worst) | sampling s | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        first = r["problems"][0].replace("|", "/") if r["problems"] else ""
        lines.append(
            f"| {r['variant']} | {r['seed']} | {'yes' if r['ok'] else 'no'} | "
            f"{r['rhat']} | {r['ess_bulk']} | {r['divergences']} | {first} | "
            f"{r['ppc']:.2f} ({r['ppc_worst']}) | {r['sampling']:.0f} | "
            f"{r['wall']:.0f} |"
        )
    lines.append("")
    for init in dict.fromkeys(r["variant"].split()[1] for r in rows):
        mine = [r for r in rows if r["variant"] == f"init {init}"]
        minor = sum(any("minor mode" in p for p in r["problems"]) for r in mine)
        lines.append(
            f"- init {init}: passes on {sum(r['ok'] for r in mine)} of {len(mine)} "
            f"seeds; a chain in a minor mode on {minor}."
        )
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    parser.add_argument(
        "--inits", nargs="+", default=["median", "uniform"], choices=["median", "uniform"]
    )
    parser.add_argument("--study-seed", type=int, default=0)
    parser.add_argument("--warmup", type=int, default=1000)
    parser.add_argument("--draws", type=int, default=1000)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    from bundled_bar import one_fit

    with tempfile.TemporaryDirectory() as tmp:
        study = make_study(Path(tmp) / "rated_v1", args.study_seed)
        about = describe(study)
        print(about, flush=True)
        rows = []
        for init in args.inits:
            for seed in args.seeds:
                row = one_fit(
                    study,
                    "defaults",
                    seed,
                    init=init,
                    chains=4,
                    warmup=args.warmup,
                    draws=args.draws,
                )
                rows.append({**row, "variant": f"init {init}"})
                print(rows[-1], flush=True)
                text = report(rows, about, args)
                if not args.no_write:  # after every fit: a stopped run keeps what it did
                    from report import write_section

                    write_section("Three rank levels", text)
    print(text)


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
