"""The JAX engine against the reference loop: same transitions, same runs, same returns."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from scipy import stats

from teachermodel import envs, feedback
from teachermodel.envs import qlearning
from teachermodel.training import engine, reference
from teachermodel.training.engine import philox
from teachermodel.training.qtamer import QTamerConfig
from teachermodel.training.teacher import SimulatedTeacher
from teachermodel.training.wrappers import teacher_rng

CATCH = envs.CATCH_SPHERO_ID


@pytest.fixture(scope="module")
def tasks():
    return {env_id: engine.task(env_id) for env_id in (envs.taxi_id(), CATCH)}


def preset(name, n_actions, **changes):
    if name is None:
        return None
    teacher = SimulatedTeacher.from_preset(name, n_actions=n_actions)
    return teacher.replace(**changes) if changes else teacher


def reference_noise(seed: int, steps: np.ndarray, agent_noise=None) -> engine.StepNoise:
    """The random numbers a reference run of ``seed`` with episode lengths ``steps`` used:
    the agent's 4 uniforms per step, the teacher generator's ``draw_noise`` per step, and the
    env's stream (one uniform per reset, one per step) laid out as the engine reads it."""
    env_seed, rng = qlearning.episode_seeds(seed)
    n, n_episodes = int(np.sum(steps)), len(steps)
    agent = rng.random((n, 4)) if agent_noise is None else agent_noise
    draws = [feedback.draw_noise(t_rng, ()) for t_rng in [teacher_rng(env_seed)] for _ in range(n)]
    teacher = feedback.Noise(
        *(np.array([getattr(d, f) for d in draws]) for f in feedback.Noise._fields)
    )
    stream = seeding.np_random(env_seed)[0].random(n + n_episodes + 1)
    episode = np.repeat(np.arange(n_episodes), steps)
    g = np.arange(n)
    env = np.stack([stream[g + episode + 1], stream[g + episode + 2]], axis=1)
    return engine.StepNoise(agent, env, teacher, float(stream[0]))


@pytest.mark.parametrize(
    "counter, key, expected",
    [  # Random123's tests/kat_vectors
        ([0, 0, 0, 0], [0, 0], [0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8]),
        ([0xFFFFFFFF] * 4, [0xFFFFFFFF] * 2, [0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD]),
        (
            [0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344],
            [0xA4093822, 0x299F31D0],
            [0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1],
        ),
    ],
)
def test_philox_gives_the_published_known_answers(counter, key, expected):
    out = philox.philox4x32([np.uint32(c) for c in counter], [np.uint32(k) for k in key])
    assert [int(w) for w in out] == expected


@pytest.mark.parametrize("env_id", [envs.taxi_id(), CATCH])
def test_random_action_sequences_give_the_env_transitions(env_id, tasks):
    seed, n_episodes = 3, 4
    agent_noise = np.random.default_rng(0).random((4 * 200, 4))
    env = gym.make(env_id)
    n_actions = env.action_space.n
    env_seed, _ = qlearning.episode_seeds(seed)
    state, _ = env.reset(seed=env_seed)
    log, lengths, t = [], [], 0
    while len(lengths) < n_episodes:  # actions floor(u * |A|), as the engine explores
        action = int(agent_noise[len(log), 1] * n_actions)
        next_state, reward, terminated, truncated, _ = env.step(action)
        log.append((state, action, reward))
        t += 1
        state = next_state
        if terminated or truncated:
            lengths.append(t)
            t = 0
            state, _ = env.reset()
    noise = reference_noise(seed, np.array(lengths), agent_noise[: len(log)])
    explore = QTamerConfig(epsilon=1.0)
    runs, (s, a, r, _, _) = engine.replay(tasks[env_id], None, noise, n_episodes, explore)
    np.testing.assert_array_equal(np.c_[s, a, r], np.array(log, dtype=float))
    np.testing.assert_array_equal(runs.steps[0], lengths)
    assert len(set(s)) > 10  # the walk went places


CASES = [
    (envs.taxi_id(), None, QTamerConfig()),
    (envs.taxi_id(), "perfect", QTamerConfig()),
    (envs.taxi_id(), "slow", QTamerConfig(rule="biasing", credit="window", window=2)),
    (envs.taxi_id(), "typical", QTamerConfig(rule="sharing", h_alpha=0.3)),
    (CATCH, "error_prone", QTamerConfig(credit="window", window=0, beta=5.0)),
    (CATCH, "slow", QTamerConfig()),
    (CATCH, "typical", QTamerConfig(rule="aware")),  # delayed, several presses a step
    # a wrong belief; its wide window often holds one state-action twice
    (
        CATCH,
        "slow",
        QTamerConfig(
            rule="aware",
            belief=SimulatedTeacher.from_preset("typical", n_actions=5).replace(
                delay=2.4, delay_shape=0.5
            ),
        ),
    ),
    (envs.taxi_id(), "lenient", QTamerConfig(rule="aware", belief="oracle", aware_beta=3.0)),
    # H's weight fading fast (alpha 0.5), and not at all
    (envs.taxi_id(), "typical", QTamerConfig(rule="aware", aware_beta=5.0, alpha=0.5)),
    (CATCH, "lenient", QTamerConfig(rule="aware", aware_beta=4.0, alpha=0.4)),
    (envs.taxi_id(), "perfect", QTamerConfig(rule="aware", aware_fade=False)),
]


@pytest.mark.parametrize(("env_id", "teacher", "config"), CASES)
def test_replay_reproduces_the_reference_run_exactly(env_id, teacher, config, tasks):
    """Given the reference loop's random numbers, the engine makes every decision the
    reference makes and computes the same tables bit for bit (FMA-proof arithmetic)."""
    task = tasks[env_id]
    who = preset(teacher, task.n_actions)
    n_episodes = 12 if env_id == CATCH else 6
    run = reference.train(env_id, who, n_episodes, seed=7, config=config)
    runs, trace = engine.replay(task, who, reference_noise(7, run.steps), n_episodes, config)
    np.testing.assert_array_equal(runs.steps[0], run.steps)
    np.testing.assert_array_equal(runs.returns[0], run.returns)
    np.testing.assert_array_equal(runs.presses[0], run.presses)
    np.testing.assert_array_equal(runs.q[0], run.q)
    np.testing.assert_array_equal(runs.h[0], run.h)
    if who is not None:
        assert run.presses.sum() > 0 and np.abs(run.h).max() > 0
    if config.rule == "aware":  # the aware rule's H is a probability less 1/|A|
        assert (run.h <= 1.0 - 1.0 / task.n_actions + 1e-12).all() and (run.h < 0).any()


def test_delayed_presses_arrive_later_and_pending_ones_at_the_episode_end(tasks):
    task = tasks[CATCH]
    who = preset("perfect", 5, delay=3.0)  # exactly 2 steps late
    run = reference.train(CATCH, who, 10, seed=1)
    _, (_, _, _, sign, arrivals) = engine.replay(task, who, reference_noise(1, run.steps), 10)
    ends = np.cumsum(run.steps) - 1
    starts = ends - run.steps + 1
    for start, end in zip(starts, ends, strict=True):
        assert (sign[start : end + 1] != 0).all()  # the perfect teacher answers every action
        if end - start >= 2:
            assert (arrivals[start : start + 2] == 0).all()  # nothing yet in steps 0 and 1
        assert arrivals[end] == min(3, end - start + 1)  # its own, and 2 pending, at the end
    assert arrivals.sum() == sign.size


@pytest.mark.parametrize(
    ("name", "changes"),
    [("perfect", {}), ("perfect", {"delay": 1.8, "delay_shape": 0.3}), ("typical", {})],
)
def test_return_distributions_of_both_engines_agree(name, changes, tasks):
    """Different random numbers, same process: the per-seed mean returns of 24 reference
    runs and 24 engine runs are two samples of one distribution."""
    task = tasks[CATCH]
    who = preset(name, task.n_actions, **changes)
    n_seeds, n_episodes = 24, 30
    ref = np.array(
        [reference.train(CATCH, who, n_episodes, seed=s).returns.mean() for s in range(n_seeds)]
    )
    jx = engine.train(task, [who] * n_seeds, range(1000, 1000 + n_seeds), n_episodes)
    fast = jx.returns.mean(axis=1)
    assert stats.ks_2samp(ref, fast).pvalue > 0.001
    se = np.sqrt(ref.var(ddof=1) / n_seeds + fast.var(ddof=1) / n_seeds)
    assert abs(ref.mean() - fast.mean()) < 4 * se
    assert jx.presses.sum() > 0


def test_results_depend_only_on_teacher_config_and_seed(tasks):
    task = tasks[CATCH]
    slow = preset("slow", 5)
    teachers = [None, preset("perfect", 5), slow, slow, preset("sparse", 5)]
    seeds = [0, 0, 0, 1, 2]
    one = engine.train(task, teachers, seeds, 30)
    other = engine.train(task, teachers[::-1], seeds[::-1], 30)  # other places in the groups
    for a, b in zip(one, other, strict=True):
        np.testing.assert_array_equal(a, b[::-1])
    assert not np.array_equal(one.returns[2], one.returns[3])  # another seed, another run
    assert one.presses[0].sum() == 0 and not one.h[0].any()  # no teacher: Q-learning


def test_a_run_with_the_callback_reports_every_run_once(tasks):
    seen = []
    runs = engine.train(
        tasks[CATCH],
        [None] * 6,
        range(6),
        30,
        callback=lambda members, r: seen.append((members, r.returns.shape)),
    )
    assert sorted(m for members, _ in seen for m in members) == list(range(6))
    assert all(shape == (len(members), 30) for members, shape in seen)
    assert runs.returns.shape == (6, 30) and (runs.steps <= 40).all()


def test_task_needs_a_step_limit_and_matching_teachers(tasks):
    with pytest.raises(ValueError, match="step limit"):
        engine.task(CATCH, limit=0)
    with pytest.raises(ValueError, match="actions"):
        engine.train(tasks[CATCH], [preset("perfect", 6)], [0], 1)
    with pytest.raises(ValueError, match="seeds"):
        engine.train(tasks[CATCH], [None], [0, 1], 1)


def test_aware_runs_do_not_depend_on_the_compiled_window_and_learn_from_the_perfect_teacher(tasks):
    """The aware kernel padded to a wider window gives the same runs; with a (slightly late)
    perfect teacher the agent learns within 40 episodes."""
    task = tasks[CATCH]
    config = QTamerConfig(rule="aware")
    teachers = [preset("typical", 5), preset("perfect", 5, delay=0.6, delay_shape=0.2)]
    one = engine.train(task, teachers, [3, 4], 40, config)
    wide = engine.train(task, teachers, [3, 4], 40, config, width=8)
    for a, b in zip(one, wide, strict=True):
        np.testing.assert_array_equal(a, b)
    assert one.returns[1, -10:].mean() > one.returns[1, :10].mean() + 50
    assert one.h[0].any() and one.presses.sum() > 0
