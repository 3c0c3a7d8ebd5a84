"""FeedbackWrapper: delays in steps, pending feedback at episode end, seeding, check_env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from teachermodel import envs
from teachermodel.training.teacher import SimulatedTeacher
from teachermodel.training.wrappers import FeedbackEvent, FeedbackWrapper, delay_steps, teacher_rng

CATCH = envs.CATCH_SPHERO_ID


@pytest.fixture(scope="module")
def taxi_q():
    return envs.q_star(envs.taxi_id())


def perfect(n_actions, **changes):
    return SimulatedTeacher.perfect(n_actions).replace(**changes)


def run(env, actions_seed, n_steps, seed=None):
    """Step with random actions; returns a list of (step, obs_before, action, info_feedback)."""
    env.action_space.seed(actions_seed)
    obs, info = env.reset(seed=seed)
    assert info["feedback"] == []
    log = []
    for t in range(n_steps):
        action = env.action_space.sample()
        nxt, _, terminated, truncated, info = env.step(action)
        log.append((t, obs, action, info["feedback"], terminated or truncated))
        obs = nxt
        if terminated or truncated:
            break
    return log


def test_delay_steps_is_floor_of_delay_over_step_seconds():
    np.testing.assert_array_equal(
        delay_steps([0.0, 1.19, 1.2, 2.39, 2.4, 3.0], 1.2), [0, 0, 1, 1, 2, 2]
    )


def test_perfect_teacher_feedback_arrives_on_the_same_step(taxi_q):
    env = FeedbackWrapper(gym.make(envs.taxi_id()), perfect(6), q=taxi_q, seed=0)
    log = run(env, actions_seed=1, n_steps=200, seed=5)
    assert len(log) == 200  # a random Taxi walk truncates at 200 steps
    for t, state, action, events, _ in log:
        expected = 1 if env.optimal[state, action] else -1
        assert events == [FeedbackEvent(value=expected, step=t, delay=0.0, late=False)]


def test_delay_of_3_seconds_arrives_two_steps_later_and_pending_comes_at_the_end():
    teacher = perfect(5, delay=3.0, delay_shape=1e-6)  # delays 3 s: floor(3 / 1.2) = 2 steps
    env = FeedbackWrapper(gym.make(CATCH), teacher, seed=0)
    # Moves only (no catch), so the 40-step limit truncates the episode.
    env.action_space.seed(0)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    answered = []
    for t in range(40):
        _, _, terminated, truncated, info = env.step(int(rng.integers(1, 5)))
        events = info["feedback"]
        if t < 39:
            assert [e.step for e in events] == ([t - 2] if t >= 2 else [])
            assert all(not e.late and abs(e.delay - 3.0) < 1e-4 for e in events)
        else:
            assert truncated and not terminated
            # The answer to step 37 arrives now on time; 38 and 39 were pending: late.
            assert [(e.step, e.late) for e in events] == [(37, False), (38, True), (39, True)]
        answered += [e.step for e in events]
    assert answered == list(range(40))  # nothing lost, nothing twice
    # Nothing carries over into the next episode.
    _, info = env.reset()
    assert info["feedback"] == []
    _, _, _, _, info = env.step(1)
    assert info["feedback"] == []


def test_pending_feedback_is_delivered_at_termination():
    teacher = perfect(5, delay=3.0, delay_shape=1e-6)
    base = gym.make(CATCH)
    env = FeedbackWrapper(base, teacher, seed=0)
    q = envs.q_star(CATCH)
    for seed in range(100):  # a start with the Sphero at least 3 moves away
        state, _ = env.reset(seed=seed)
        _, _, d_x, d_y = envs.decode(state)
        if abs(d_x) + abs(d_y) >= 3:
            break
    delivered, t, terminated = [], 0, False
    while not terminated:  # the optimal policy walks to the Sphero and catches it
        state, _, terminated, truncated, info = env.step(int(np.argmax(q[state])))
        assert not truncated
        delivered += info["feedback"]
        t += 1
    assert t >= 4  # long enough for two answers to be pending at the catch
    assert [e.step for e in delivered] == list(range(t))
    assert all(e.value == 1 for e in delivered)  # every optimal action got +1
    assert [e.late for e in delivered] == [False] * (t - 2) + [True, True]


def test_events_within_a_step_are_ordered_by_press_time(taxi_q):
    teacher = SimulatedTeacher.from_preset("slow", n_actions=6)
    env = FeedbackWrapper(gym.make(envs.taxi_id()), teacher, q=taxi_q)
    log = run(env, actions_seed=0, n_steps=200, seed=11)
    for t, _, _, events, done in log:
        times = [e.step * env.step_seconds + e.delay for e in events]
        assert times == sorted(times)
        for e in events:
            assert e.step <= t
            if not e.late:
                assert e.step + delay_steps(e.delay, env.step_seconds) == t
            else:
                assert done and e.step + delay_steps(e.delay, env.step_seconds) > t


def test_same_seed_gives_the_same_feedback_stream(taxi_q):
    teacher = SimulatedTeacher.from_preset("typical", n_actions=6)
    env = FeedbackWrapper(gym.make(envs.taxi_id()), teacher, q=taxi_q)
    a = run(env, actions_seed=4, n_steps=200, seed=21)
    b = run(env, actions_seed=4, n_steps=200, seed=21)
    c = run(env, actions_seed=4, n_steps=200, seed=22)
    stream = lambda log: [(t, ev) for t, _, _, events, _ in log for ev in events]  # noqa: E731
    assert stream(a) == stream(b)
    assert stream(a) != stream(c)
    assert len(stream(a)) > 50  # a typical teacher answers most actions


def test_teacher_stream_is_not_the_env_stream():
    """The teacher's generator is a child of SeedSequence(seed), not a replay of np_random."""
    env_rng, _ = gym.utils.seeding.np_random(9)
    assert not np.array_equal(teacher_rng(9).random(8), env_rng.random(8))
    np.testing.assert_array_equal(teacher_rng(9).random(8), teacher_rng(9).random(8))


def test_wrapper_passes_everything_else_through():
    teacher = SimulatedTeacher.from_preset("typical", n_actions=5)
    plain, wrapped = gym.make(CATCH), FeedbackWrapper(gym.make(CATCH), teacher)
    o1, _ = plain.reset(seed=1)
    o2, _ = wrapped.reset(seed=1)
    assert o1 == o2
    for action in [1, 1, 3, 0, 4, 2]:
        r1, r2 = plain.step(action), wrapped.step(action)
        assert r1[:4] == r2[:4]
        assert {k: v for k, v in r2[4].items() if k != "feedback"} == r1[4]


@pytest.mark.parametrize("env_id", [CATCH, "taxi"])
# check_env warns (warnings are errors here) that a wrapped env is checked rather than
# env.unwrapped; checking the wrapper is the point, so that one warning is ignored.
@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")
def test_check_env_passes(env_id, taxi_q):
    if env_id == "taxi":
        env_id, q, n = envs.taxi_id(), taxi_q, 6
    else:
        q, n = None, 5
    env = FeedbackWrapper(
        gym.make(env_id), SimulatedTeacher.from_preset("typical", n_actions=n), q=q
    )
    # The render check makes the env in each of its declared render modes; Taxi's "human"
    # and "rgb_array" need pygame, which is not a dependency of this project.
    check_env(env, skip_render_check=True)
    # spec.make rebuilds the wrapper from its recorded constructor arguments.
    remade = env.spec.make()
    assert isinstance(remade, FeedbackWrapper)
    remade.close()


def test_rejects_mismatched_teacher_or_q(taxi_q):
    with pytest.raises(ValueError, match="5 actions"):
        FeedbackWrapper(gym.make(envs.taxi_id()), perfect(5), q=taxi_q)
    with pytest.raises(ValueError, match="shape"):
        FeedbackWrapper(gym.make(envs.taxi_id()), perfect(6), q=taxi_q[:10])
    with pytest.raises(ValueError, match="step_seconds"):
        FeedbackWrapper(gym.make(envs.taxi_id()), perfect(6), q=taxi_q, step_seconds=0.0)
    with pytest.raises(TypeError, match="Discrete"):
        FeedbackWrapper(gym.make("CartPole-v1"), perfect(2), q=np.zeros((1, 2)))
    env = FeedbackWrapper(gym.make(envs.taxi_id()), perfect(6), q=taxi_q)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
