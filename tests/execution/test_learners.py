"""Learner maths: Eq. 8 Monte Carlo against brute force, first vs every visit, SMDP Q-learning."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macrolab import registry
from macrolab.errors import ConfigError
from macrolab.execution.learners import Decision, EpsilonSchedule, MonteCarlo, SMDPQLearning


def brute_force_mc(episodes, n_states, n_macros, gamma, first_visit):
    """Average of every stored return (or first-visit return), the definition of Eq. 8."""
    returns = defaultdict(list)
    for decisions in episodes:
        g = [0.0] * (len(decisions) + 1)
        for j in range(len(decisions) - 1, -1, -1):
            g[j] = decisions[j].reward + gamma ** decisions[j].ticks * g[j + 1]
        seen = set()
        for j, d in enumerate(decisions):
            if first_visit and (d.state, d.macro) in seen:
                continue
            seen.add((d.state, d.macro))
            returns[(d.state, d.macro)].append(g[j])
    q = np.zeros((n_states, n_macros))
    for (s, b), values in returns.items():
        q[s, b] = np.mean(values)
    return q


decision = st.builds(
    Decision,
    state=st.integers(0, 2),
    macro=st.integers(0, 1),
    reward=st.floats(-10, 10, allow_nan=False),
    ticks=st.integers(1, 6),
    next_state=st.integers(0, 2),
    terminal=st.just(False),
)


@settings(max_examples=60, deadline=None)
@given(
    episodes=st.lists(st.lists(decision, min_size=1, max_size=8), min_size=1, max_size=6),
    gamma=st.sampled_from([1.0, 0.9]),
    first_visit=st.booleans(),
)
def test_monte_carlo_equals_brute_force_average(episodes, gamma, first_visit):
    learner = MonteCarlo(n_states=3, n_macros=2, gamma=gamma, first_visit=first_visit)
    for decisions in episodes:
        learner.end_episode(decisions)
    expected = brute_force_mc(episodes, 3, 2, gamma, first_visit)
    np.testing.assert_allclose(learner.q, expected, rtol=1e-9, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    returns=st.lists(st.floats(-50, 50, allow_nan=False), min_size=1, max_size=30),
    alpha=st.sampled_from([1.0, 0.5, 0.3, 0.1]),
    initial_q=st.sampled_from([0.0, 40.0]),
)
def test_constant_step_averages_until_1_over_alpha_then_weights_by_recency(
    returns, alpha, initial_q
):
    learner = MonteCarlo(n_states=1, n_macros=2, step_size=alpha, initial_q=initial_q)
    for g in returns:
        learner.end_episode([Decision(0, 1, g, 1, 0, True)])
    warmup = [n for n in range(1, len(returns) + 1) if alpha * n <= 1.0]
    expected = float(np.mean(returns[: len(warmup)]))  # the plain average first ...
    for g in returns[len(warmup) :]:  # ... then Q += alpha (G - Q)
        expected += alpha * (g - expected)
    assert learner.q[0, 1] == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert learner.q[0, 0] == initial_q  # untried: still the prior


def test_every_visit_and_first_visit_differ_on_a_revisit():
    # (0, 1) is visited twice: returns 1 + 2 + 4 = 7 (first) and 4 (second).
    episode = [Decision(0, 1, 1.0, 1, 2, False), Decision(2, 0, 2.0, 1, 0, False),
               Decision(0, 1, 4.0, 1, 0, True)]  # fmt: skip
    every = MonteCarlo(n_states=3, n_macros=2)
    first = MonteCarlo(n_states=3, n_macros=2, first_visit=True)
    every.end_episode(episode)
    first.end_episode(episode)
    assert every.q[0, 1] == pytest.approx((7.0 + 4.0) / 2)
    assert first.q[0, 1] == pytest.approx(7.0)
    assert every.visits[0, 1] == 2 and first.visits[0, 1] == 1
    # where nothing repeats they agree
    assert every.q[2, 0] == first.q[2, 0] == pytest.approx(6.0)


def test_smdp_q_learning_discounts_by_gamma_to_the_tau():
    learner = SMDPQLearning(n_states=2, n_macros=2, alpha=0.5, gamma=0.9)
    learner.q[1] = [1.0, 4.0]
    learner.q[0, 1] = 1.0
    learner.observe(Decision(state=0, macro=1, reward=2.0, ticks=3, next_state=1, terminal=False))
    # target = 2 + 0.9**3 * 4 = 4.916; Q = 1 + 0.5 * (4.916 - 1) = 2.958
    assert learner.q[0, 1] == pytest.approx(2.958)
    learner.observe(Decision(0, 1, 2.0, 3, 1, terminal=True))  # no bootstrap after the end
    assert learner.q[0, 1] == pytest.approx(2.958 + 0.5 * (2.0 - 2.958))


def test_random_tie_breaking_spreads_over_macros_when_q_is_zero():
    learner = MonteCarlo(n_states=1, n_macros=5, epsilon_start=0.0, epsilon_end=0.0)
    rng = np.random.default_rng(0)
    picks = {learner.choose(0, rng, 0.0) for _ in range(200)}
    assert picks == set(range(5))
    learner.q[0, 3] = 1.0
    assert {learner.choose(0, rng, 0.0) for _ in range(50)} == {3}


def test_epsilon_schedules():
    linear = EpsilonSchedule(1.0, 0.0, 10, "linear")
    assert linear(0) == 1.0 and linear(5) == pytest.approx(0.5) and linear(20) == 0.0
    expo = EpsilonSchedule(1.0, 0.01, 10, "exponential")
    assert expo(10) == pytest.approx(0.01) and expo(5) == pytest.approx(0.1)
    assert EpsilonSchedule(0.3, 0.0, 10, "constant")(99) == 0.3
    with pytest.raises(ConfigError, match="epsilon_schedule"):
        EpsilonSchedule(1.0, 0.0, 10, "cosine")


def test_learners_build_from_config():
    mc = registry.build(
        "learner", {"name": "monte_carlo", "first_visit": True}, n_states=4, n_macros=3
    )
    assert isinstance(mc, MonteCarlo) and mc.first_visit and mc.q.shape == (4, 3)
    with pytest.raises(ConfigError, match="alpah"):
        registry.build("learner", {"name": "q_learning", "alpah": 0.1}, n_states=4, n_macros=3)


def test_initial_q_is_a_prior_that_monte_carlo_replaces_on_the_first_visit():
    learner = MonteCarlo(n_states=2, n_macros=2, initial_q=-50.0)
    assert np.all(learner.q == -50.0)
    learner.end_episode([Decision(0, 1, 3.0, 2, 1, True)])
    assert learner.q[0, 1] == 3.0 and learner.q[0, 0] == -50.0


def test_ucb_tries_every_macro_once_before_repeating_one():
    learner = MonteCarlo(n_states=1, n_macros=6, ucb_c=1.0)
    rng = np.random.default_rng(3)
    tried = []
    for _ in range(6):
        macro = learner.choose(0, rng, 0.0)
        tried.append(macro)
        learner.end_episode([Decision(0, macro, float(macro), 1, 0, True)])
    assert sorted(tried) == list(range(6))


def test_ucb_bonus_shrinks_with_visits_and_greedy_ignores_it():
    learner = MonteCarlo(n_states=1, n_macros=2, ucb_c=2.0)
    learner.q[0] = [1.0, 0.5]
    learner.visits[0] = [99, 1]  # ln 100 = 4.6: bonus 2.0 * 0.216 = 0.43 against 2.0 * 2.15 = 4.3
    rng = np.random.default_rng(0)
    assert learner.choose(0, rng, 0.0) == 1
    assert learner.greedy(0, rng) == 0
    learner.visits[0] = [10, 10_000]
    assert learner.choose(0, rng, 0.0) == 0


@settings(max_examples=100, deadline=None)
@given(
    q=st.lists(st.floats(-100, 100), min_size=2, max_size=8),
    visits=st.lists(st.integers(0, 1000), min_size=8, max_size=8),
    c=st.floats(0.01, 50),
)
def test_ucb_scores_are_ucb1(q, visits, c):
    from macrolab.execution.learners import ucb_scores

    q_row = np.array(q)
    visits_row = np.array(visits[: len(q)], dtype=np.int64)
    scores = ucb_scores(q_row, visits_row, c)
    total = visits_row.sum()
    for b in range(len(q)):
        if visits_row[b] == 0:
            assert scores[b] == np.inf
        else:
            log_total = np.log(total) if total > 1 else 0.0
            expected = q_row[b] + c * np.sqrt(log_total / visits_row[b])
            assert scores[b] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_ucb_c_must_not_be_negative():
    with pytest.raises(ConfigError, match="ucb_c"):
        registry.build("learner", {"name": "q_learning", "ucb_c": -1.0}, n_states=2, n_macros=2)


def test_one_state_per_episode_explores_in_one_state_and_keeps_every_choice():
    learner = MonteCarlo(n_states=6, n_macros=5, exploration="one_state_per_episode")
    learner.q[:, 0] = 1.0  # greedy: macro 0 everywhere
    rng = np.random.default_rng(7)
    for _ in range(200):
        learner.start_episode()
        visits = [s % 6 for s in range(18)]  # every state three times
        picks = {}
        for state in visits:
            macro = learner.choose(state, rng, 0.5)
            assert picks.setdefault(state, macro) == macro  # a state keeps its macro
        assert sum(macro != 0 for macro in picks.values()) <= 1  # at most one explored state
    learner.start_episode()
    assert {learner.choose(s, rng, 0.0) for s in range(6)} == {0}


def test_exploration_mode_is_checked():
    with pytest.raises(ConfigError, match="exploration must be one of"):
        registry.build(
            "learner", {"name": "monte_carlo", "exploration": "boltzmann"}, n_states=2, n_macros=2
        )


def test_over_tilings_q_is_the_mean_of_the_tables_and_each_table_is_eq8():
    n_tile = 3
    learner = MonteCarlo(n_states=2 * n_tile, n_macros=2, gamma=1.0)
    learner.use_tilings(2, n_tile)
    state = 2 + n_tile * 1  # cell 2 in tiling 0, cell 1 in tiling 1
    assert learner.rows(state) == [2, n_tile + 1]
    learner.end_episode([Decision(state, 1, 4.0, 1, 0, True)])
    other = 2 + n_tile * 0  # shares tiling 0's cell only
    learner.end_episode([Decision(other, 1, 2.0, 1, 0, True)])
    assert learner.q[2, 1] == pytest.approx(3.0)  # tiling 0: mean of 4 and 2
    assert learner.q[n_tile + 1, 1] == 4.0 and learner.q[n_tile + 0, 1] == 2.0
    assert learner.values(state)[1] == pytest.approx((3.0 + 4.0) / 2)
    assert learner.values(other)[1] == pytest.approx((3.0 + 2.0) / 2)
    assert learner.greedy(state, np.random.default_rng(0)) == 1


def test_tilings_refuse_what_needs_a_single_grid():
    with pytest.raises(ConfigError, match="first_visit needs a single grid"):
        MonteCarlo(n_states=4, n_macros=2, first_visit=True).use_tilings(2, 2)
    with pytest.raises(ConfigError, match="ucb_c needs a single grid"):
        SMDPQLearning(n_states=4, n_macros=2, ucb_c=1.0).use_tilings(2, 2)


def test_each_learner_names_the_update_the_compiled_path_runs():
    """compiled_parameters()'s kind code is what the compiled loop dispatches on; Q-learning has
    no first-visit option, so it takes tilings that first-visit Monte Carlo refuses."""
    from macrolab.execution.learners import MONTE_CARLO, Q_LEARNING

    mc = MonteCarlo(n_states=4, n_macros=2, step_size=0.5, gamma=0.9)
    q = SMDPQLearning(n_states=4, n_macros=2, alpha=0.2, gamma=0.8)
    assert mc.compiled_parameters() == (MONTE_CARLO, 0.9, 0.5, False)
    assert q.compiled_parameters() == (Q_LEARNING, 0.8, 0.2, False)
    assert MONTE_CARLO != Q_LEARNING
    q.use_tilings(2, 2)
    assert q.tilings == 2 and not q.first_visit
