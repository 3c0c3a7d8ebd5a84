"""Tabular Q-learning, the §4.3 optimal agent (teachermodel.envs.qlearning.train_oracle) and Q-TAMER
(teachermodel.training.qtamer)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from teachermodel import feedback
from teachermodel.envs import CATCH_SPHERO_ID, optimal_return, q_star
from teachermodel.envs.qlearning import (
    QLearner,
    best_window_mean,
    evaluate,
    linear_epsilon,
    train_oracle,
    train_q_learning,
)
from teachermodel.training import aware
from teachermodel.training.qtamer import QTamer, QTamerConfig, credit_weights
from teachermodel.training.teacher import SimulatedTeacher


def test_update_is_the_q_learning_rule(rng):
    agent = QLearner(3, 2, rng, alpha=0.5, gamma=0.9)
    agent.q[1] = [2.0, 4.0]
    error = agent.update(0, 1, -1.0, 1, terminated=False)
    assert error == pytest.approx(-1.0 + 0.9 * 4.0)
    assert agent.q[0, 1] == pytest.approx(0.5 * (-1.0 + 3.6))
    error = agent.update(2, 0, 10.0, 1, terminated=True)  # terminal: no bootstrap
    assert error == 10.0 and agent.q[2, 0] == 5.0


def test_act_is_greedy_with_random_tie_breaking(rng):
    agent = QLearner(2, 4, rng)
    agent.q[0] = [0.0, 1.0, 1.0, -1.0]
    picks = {agent.act(0) for _ in range(200)}
    assert picks == {1, 2}
    agent.q[1] = [0.0, 0.0, 3.0, 0.0]
    assert all(agent.act(1) == 2 for _ in range(50))
    explored = np.bincount([agent.act(1, epsilon=1.0) for _ in range(4000)], minlength=4)
    assert explored.min() > 850  # uniform: 1000 expected each


def test_linear_epsilon():
    schedule = linear_epsilon(1.0, 0.0, 10)
    assert [schedule(e) for e in (0, 5, 10, 50)] == [1.0, 0.5, 0.0, 0.0]


def test_best_window_mean():
    returns = np.r_[np.zeros(100), np.ones(100), np.zeros(100)]
    assert best_window_mean(returns) == 1.0
    assert best_window_mean(np.arange(5.0), window=2) == 3.5
    with pytest.raises(ValueError, match="at least"):
        best_window_mean(np.zeros(99))


def test_training_is_reproducible():
    def run(seed):
        return train_q_learning(gym.make(CATCH_SPHERO_ID), 200, seed=seed, epsilon=0.2)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.returns, b.returns)
    assert not np.array_equal(a.returns, c.returns)
    assert a.returns.shape == (200,)


def test_training_needs_discrete_spaces():
    with pytest.raises(TypeError, match="Discrete"):
        train_q_learning(gym.make("CartPole-v1"), 1, seed=0)


def test_cliff_walking_q_learning_finds_the_optimal_path():
    env = gym.make("CliffWalking-v1")
    trained = train_q_learning(env, 500, seed=0, alpha=0.5, gamma=1.0, epsilon=0.1)
    assert optimal_return(env, trained.q, horizon=100) == -13.0


def test_catch_sphero_oracle_catches_in_at_least_90_percent():
    trained = train_oracle(CATCH_SPHERO_ID, 2000, seed=0)
    env = gym.make(CATCH_SPHERO_ID)
    result = evaluate(env, trained.q, 1000, seed=1)
    assert result.terminated.mean() >= 0.9
    assert (result.lengths <= 40).all()
    caught = result.terminated
    assert (result.returns[caught] > 0).all() and (result.returns[~caught] <= -40).all()
    # The learned greedy policy is near the exact optimum (96.8).
    assert optimal_return(env, trained.q) > 0.98 * optimal_return(env, q_star(env))


def test_oracle_benchmark_runs_with_tiny_settings(capsys):
    import runpy
    from pathlib import Path

    script = Path(__file__).parents[2] / "benchmarks" / "oracle.py"
    bench = runpy.run_path(str(script), run_name="oracle_benchmark")
    bench["main"](["--taxi-episodes", "300", "--catch-episodes", "300", "--no-write"])
    out = capsys.readouterr().out
    assert "### Taxi" in out and "catch rate within 40 steps" in out and "appended" not in out


# ---- Q-TAMER ------------------------------------------------------------------------------


def perfect(n_actions, **changes):
    teacher = SimulatedTeacher.perfect(n_actions)
    return teacher.replace(**changes) if changes else teacher


def test_qtamer_config_defaults_and_validation():
    config = QTamerConfig()
    assert (config.rule, config.beta, config.h_alpha, config.credit) == (
        "shaping",
        10.0,
        1.0,
        "delay",
    )
    assert config.coefficients == (10.0, 0.0, 0.0)
    assert QTamerConfig(rule="biasing", beta=2.0).coefficients == (0.0, 2.0, 0.0)
    assert QTamerConfig(rule="sharing", share=0.3).coefficients == (0.0, 0.0, 0.3)
    for bad in (
        {"rule": "mixing"},
        {"credit": "gamma"},
        {"epsilon": 1.5},
        {"window": -1},
        {"window": 1.5},
        {"beta": float("inf")},
        {"h_alpha": -0.1},
    ):
        with pytest.raises(ValueError):
            QTamerConfig(**bad)


def test_credit_weights_window_and_delay_kernels():
    window = QTamerConfig(credit="window", window=3)
    np.testing.assert_allclose(credit_weights(window), [0.25] * 4)
    np.testing.assert_allclose(credit_weights(QTamerConfig(credit="window", window=0)), [1.0])
    delay = QTamerConfig(credit="delay")
    # A fixed delay of 3 s at 1.2 s per step: every press is exactly 2 steps late.
    np.testing.assert_allclose(credit_weights(delay, perfect(6, delay=3.0)), [0, 0, 1])
    np.testing.assert_allclose(credit_weights(delay, perfect(6)), [1])  # no delay
    np.testing.assert_allclose(credit_weights(delay), [1])  # no teacher, no presses
    spread = credit_weights(delay, perfect(6, delay=1.8, delay_shape=0.3))
    assert spread.sum() == pytest.approx(1.0) and spread.argmax() == 1 and spread[0] > 0
    assert spread.size == 4  # 99.9% of a log-normal with mean 1.5 steps lies below 4 steps
    with pytest.raises(ValueError, match="beyond"):
        credit_weights(delay, perfect(6, delay=600.0))


def test_qtamer_act_draws_four_uniforms_and_breaks_ties_with_the_third():
    agent = QTamer(2, 4, np.random.default_rng(5), QTamerConfig(epsilon=0.0))
    agent.q[0] = [1.0, 0.0, 1.0, 1.0]
    twin = np.random.default_rng(5)
    for _ in range(50):
        _, _, u_tie, _ = twin.random(4)
        assert agent.act(0, epsilon=0.0) == [0, 2, 3][int(u_tie * 3)]
    explore = QTamer(2, 4, np.random.default_rng(6))
    twin = np.random.default_rng(6)
    for _ in range(50):
        _, u_action, _, _ = twin.random(4)
        assert explore.act(1, epsilon=1.0) == int(u_action * 4)


def test_rules_biasing_and_sharing_change_what_the_policy_maximises():
    biasing = QTamer(1, 3, np.random.default_rng(0), QTamerConfig(rule="biasing", beta=2.0))
    biasing.q[0], biasing.h[0] = [1.0, 0.0, 0.0], [0.0, 1.0, -1.0]
    assert all(biasing.act(0) == 1 for _ in range(20))  # Q + 2 H = [1, 2, -2]
    always = QTamer(1, 3, np.random.default_rng(0), QTamerConfig(rule="sharing", share=1.0))
    always.q[0], always.h[0] = [1.0, 0.0, 0.0], [0.0, 0.0, 0.5]
    assert all(always.act(0) == 2 for _ in range(20))  # follows argmax H
    never = QTamer(1, 3, np.random.default_rng(0), QTamerConfig(rule="sharing", share=0.0))
    never.q[0], never.h[0] = [1.0, 0.0, 0.0], [0.0, 0.0, 0.5]
    assert all(never.act(0) == 0 for _ in range(20))


def test_feedback_credits_the_window_with_the_mean_then_shapes_the_q_update():
    config = QTamerConfig(credit="window", window=1, h_alpha=0.5, beta=2.0, alpha=1.0, gamma=0.5)
    agent = QTamer(4, 2, np.random.default_rng(0), config)
    agent.begin_episode()
    agent.observe(0, 1, -1.0, 1, False, feedback=[])  # no press yet: H unchanged
    assert not agent.h.any() and agent.q[0, 1] == -1.0
    # Two presses arrive at step 1 (net (+1 - 1 + 1) / 3): both steps get half of it.
    agent.observe(1, 0, -1.0, 2, False, feedback=[1, -1, 1])
    c = 0.5 * 0.5  # h_alpha * c[d], c = (1/2, 1/2)
    assert agent.h[1, 0] == pytest.approx(c * (1 / 3)) and agent.h[0, 1] == pytest.approx(
        c * (1 / 3)
    )
    # Shaping: the target is r + beta * H(s, a) (+ gamma max Q(s')), with H already updated.
    assert agent.q[1, 0] == pytest.approx(-1.0 + 2.0 * agent.h[1, 0])
    agent.begin_episode()  # feedback never credits the previous episode's steps
    agent.observe(3, 1, 0.0, 3, True, feedback=[-1])
    assert agent.h[3, 1] == pytest.approx(-c) and agent.h[1, 0] == pytest.approx(c / 3)


def test_perfect_teacher_teaches_taxi_faster_than_no_teacher():
    from teachermodel import envs
    from teachermodel.training import reference

    taxi = envs.taxi_id()
    q = envs.q_star(taxi)
    taught = [reference.train(taxi, perfect(6), 25, seed=s, q=q) for s in range(2)]
    alone = [reference.train(taxi, None, 25, seed=s, q=q) for s in range(2)]
    for with_teacher, without in zip(taught, alone, strict=True):
        assert with_teacher.returns.mean() > without.returns.mean() + 50
        assert with_teacher.steps.sum() < 0.5 * without.steps.sum()
        assert (with_teacher.presses == with_teacher.steps).all()  # one press per action
        assert without.presses.sum() == 0 and not without.h.any()


# ---- the teacher-aware rule ---------------------------------------------------------------


def slow_aware(n_states, n_actions, credit, table, steps):
    """The aware rule's update written out with whole NumPy vectors (module docstring of
    `teachermodel.training.aware`), for ``steps`` of ``(state, action, presses)`` and
    ``"end"`` (the episode ends): returns the rank posteriors and H."""
    post = np.full((n_states, n_actions, n_actions), 1.0 / n_actions)
    window = []  # [state, action, answered], newest first
    optimal = np.arange(n_actions) == n_actions - 1

    def bayes(s, a, likelihood):
        row = post[s, a] * likelihood
        post[s, a] = row / row.sum()

    def silent(entry):
        m = min(entry[2], 1.0)
        if m < 1.0:
            bayes(entry[0], entry[1], m + (1.0 - m) * table[2])

    for step in steps:
        if step == "end":
            for entry in window:
                silent(entry)
            window = []
            continue
        s, a, presses = step
        if len(window) == len(credit):
            silent(window.pop())
        window.insert(0, [s, a, 0.0])
        for sign in sorted(presses, reverse=True):
            like = table[0] if sign > 0 else table[1]
            c = np.asarray(credit[: len(window)])
            pbar = np.array([post[e[0], e[1]] @ like for e in window])
            z = c @ pbar
            for d, e in enumerate(window):
                if c[d] > 0:
                    bayes(e[0], e[1], c[d] * like + z - c[d] * pbar[d])
                    e[2] += c[d] * pbar[d] / z
    return post, post[..., optimal].sum(axis=-1) - 1.0 / n_actions


def aware_agent(teacher, credit, n_states=3):
    config = QTamerConfig(rule="aware", alpha=0.0)
    table = aware.outcome_table(teacher, teacher.n_actions)
    return QTamer(n_states, teacher.n_actions, np.random.default_rng(0), config, credit, table)


@pytest.mark.parametrize(
    "teacher",
    [
        SimulatedTeacher(
            feedback.Attributes(0.9, 1.5, 0.55, 0.7, 0.8), n_actions=4, kappa=8.0, delay_shape=0.5
        ),
        SimulatedTeacher(feedback.Attributes(0.6, 0.9, 0.3, 0.35, 0.65), n_actions=5, kappa=25.0),
    ],
)
def test_aware_rule_matches_the_slow_numpy_version_on_hand_made_feedback(teacher):
    credit = np.array([0.2, 0.5, 0.3])
    steps = [
        (0, 1, []),
        (1, 2, [1]),
        (2, 0, []),
        (0, 1, [-1, 1]),
        (1, 3, []),
        (1, 2, []),
        "end",
        (2, 1, [1]),
        (2, 1, [-1]),
        (0, 0, [1, 1, -1]),
        "end",
        (1, 0, []),
    ]
    agent = aware_agent(teacher, credit)
    agent.begin_episode()
    for step in steps:
        if step == "end":
            agent.end_episode()
            agent.begin_episode()
        else:
            s, a, presses = step
            agent.observe(s, a, -1.0, s, False, feedback=presses)
    post, h = slow_aware(3, teacher.n_actions, credit, agent.table, steps)
    np.testing.assert_allclose(agent.posterior, post, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(agent.h, h, rtol=1e-12, atol=1e-15)
    assert np.allclose(agent.posterior.sum(axis=-1), 1.0)
    assert (np.abs(agent.h) > 1e-3).sum() >= 5 and not agent.q.any()  # alpha 0: Q stays 0
    changed = ~np.isclose(agent.posterior, 1.0 / teacher.n_actions).all(axis=-1)
    assert changed[2, 1] and changed[1, 3]  # pressed twice; silence only (its episode ended)
    assert not changed[1, 0]  # still in the window: no evidence yet


def one_press_h(teacher, sign):
    """H of an action after one press of ``sign`` (no delay, one step)."""
    agent = aware_agent(teacher, [1.0], n_states=1)
    agent.begin_episode()
    agent.observe(0, 0, 0.0, 0, False, feedback=[sign])
    return agent.h[0, 0]


def test_aware_rule_reads_presses_and_silence_by_the_teacher_model():
    base = SimulatedTeacher(feedback.Attributes(0.9, 0.0, 0.6, 0.5, 0.9), n_actions=5, kappa=10.0)
    lenient, strict = base.replace(strictness=0.2), base.replace(strictness=0.95)
    assert one_press_h(strict, 1) > one_press_h(base, 1) > one_press_h(lenient, 1) > 0
    assert one_press_h(SimulatedTeacher.perfect(5), 1) == pytest.approx(0.8, abs=1e-2)  # ≈ 1
    # Bias suppresses a sign by the same factor at every rank: one press means the same,
    # but silence now says "probably the suppressed sign", the more so the higher F.
    biased = base.replace(bias=0.85)  # most -1s suppressed
    assert one_press_h(biased, -1) == pytest.approx(one_press_h(base, -1), rel=1e-9)

    def after_silence(teacher):
        agent = aware_agent(teacher, [1.0], n_states=1)
        agent.begin_episode()
        agent.observe(0, 0, 0.0, 0, False)
        agent.end_episode()
        return agent.h[0, 0]

    assert abs(after_silence(base)) < 1e-12  # unbiased: silence says nothing
    frequent, rare = (
        after_silence(biased.replace(frequency=0.95)),
        after_silence(biased.replace(frequency=0.2)),
    )
    assert frequent < rare < 0 and frequent < -0.05


def test_aware_credit_follows_the_belief_and_beliefs_are_checked():
    slow = SimulatedTeacher(feedback.Attributes(1.0, 3.0, 1.0, 0.5, 1.0), n_actions=5)
    config = QTamerConfig(rule="aware", belief="oracle")
    np.testing.assert_allclose(credit_weights(config, slow), [1.0])  # the perfect teacher: no delay
    np.testing.assert_allclose(credit_weights(QTamerConfig(rule="aware"), slow), [0, 0, 1])
    np.testing.assert_allclose(credit_weights(QTamerConfig(), slow), [0, 0, 1])
    assert QTamerConfig(rule="aware", aware_beta=2.0).coefficients == (0.0, 2.0, 0.0)
    with pytest.raises(ValueError, match="belief"):
        QTamerConfig(rule="aware", belief="mean")
    with pytest.raises(ValueError, match="actions"):
        aware.belief_teacher(SimulatedTeacher.perfect(4), slow)
    with pytest.raises(ValueError, match="outcome table"):
        QTamer(2, 5, np.random.default_rng(0), config)


@pytest.mark.parametrize("fade", [True, False])
def test_aware_rule_fades_h_as_q_washes_out_its_initial_values(fade):
    """The policy's values against the rule written out: ``Q + beta * w * H`` with ``w`` the
    mean over the state's actions of ``(1 - alpha) ** (the entry's Q updates)``."""
    teacher = SimulatedTeacher(feedback.Attributes(0.9, 0.0, 0.6, 0.3, 0.9), n_actions=4, kappa=9.0)
    config = QTamerConfig(rule="aware", aware_beta=2.5, alpha=0.3, aware_fade=fade)
    table = aware.outcome_table(teacher, 4)
    agent = QTamer(2, 4, np.random.default_rng(0), config, [1.0], table)
    steps = [(0, 1, [1]), (0, 3, []), (0, 2, [-1]), (1, 3, [1]), (0, 1, [1]), (0, 0, [])]
    count = np.zeros((2, 4))
    agent.begin_episode()
    for s, a, presses in steps:
        agent.observe(s, a, -1.0, 1 - s, False, feedback=presses)
        count[s, a] += 1
    weight = ((1.0 - 0.3) ** count).mean(axis=1, keepdims=True) if fade else np.ones((2, 1))
    expected = agent.q + 2.5 * weight * agent.h
    for s in (0, 1):
        np.testing.assert_allclose(agent.action_values(s), expected[s], rtol=1e-12, atol=1e-15)
    assert (np.abs(agent.h[0]) > 0).sum() >= 2 and (weight < 1).any() == fade
    # Q's own experience supersedes the teacher's: a washed-out state follows Q alone
    for _ in range(200):
        for a in range(4):
            agent.observe(1, a, -1.0, 1, False)
    limit = 0.0 if fade else 2.5 * agent.h[1]
    np.testing.assert_allclose(agent.action_values(1) - agent.q[1], limit, atol=1e-12)
    with pytest.raises(ValueError, match="aware_fade"):
        QTamerConfig(rule="aware", aware_fade="state")
