"""Policy Generator (registry ``learner``): tabular learners over (state, macro).

The agent only ever chooses macros. Each decision is one SMDP step: in state ``s`` it runs macro
``b`` for ``tau`` ticks, collecting ``R`` (the per-tick rewards discounted inside the macro,
``R = sum_i gamma^i r_i``; the plain sum when ``gamma = 1``), and lands in ``s'``.

- :class:`MonteCarlo` is the paper's Eq. 8: ``Q(s, b) = average(Returns(s, b))``, Q starting at
  0, kept as incremental means (a visit count per pair, never a list of returns). Every-visit by
  default, first-visit as an option. Returns discount by elapsed ticks, ``G_t = R_t +
  gamma^tau_t G_{t+1}``.
- :class:`SMDPQLearning` is SMDP Q-learning: ``Q(s, b) += alpha [R + gamma^tau max_b' Q(s', b')
  - Q(s, b)]``, with no bootstrap from a terminal state (a time-limit truncation still
  bootstraps).

Both choose epsilon-greedily with a schedule over episodes and break ties among equal Q values
at random, so that with Q = 0 everywhere the greedy choice is not always macro 0. With
``ucb_c > 0`` the non-exploratory choice maximises the UCB1 score instead of Q (count-based
exploration, untried macros first); greedy evaluation always uses Q alone. With
``exploration: one_state_per_episode`` an episode explores in one grid state at most, and every
state keeps its macro for the whole episode (:meth:`TabularLearner.choose`).

Random numbers are drawn only as ``rng.random()`` doubles, in a fixed order (one draw to decide
exploration when epsilon > 0, one to pick the explored macro or the tie), so the compiled path
(:mod:`macrolab.execution.compiled`), which passes the same ``numpy.random.Generator`` into numba,
consumes the identical stream and makes the identical choices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from macrolab.errors import ConfigError
from macrolab.protocols import Decision
from macrolab.registry import register

EPSILON_SCHEDULES = ("constant", "linear", "exponential")
#: ``learner.exploration``: where an episode explores (:meth:`TabularLearner.choose`).
EXPLORATION_MODES = ("epsilon_greedy", "one_state_per_episode")


@dataclass(frozen=True)
class EpsilonSchedule:
    """Exploration rate per episode: ``start`` -> ``end`` over ``decay_episodes`` episodes.

    ``linear`` interpolates; ``exponential`` decays geometrically from ``start`` to ``end``;
    ``constant`` stays at ``start``. After ``decay_episodes`` the rate stays at ``end``.
    """

    start: float
    end: float
    decay_episodes: int
    kind: str = "linear"

    def __post_init__(self) -> None:
        if self.kind not in EPSILON_SCHEDULES:
            raise ConfigError(
                f"learner.epsilon_schedule must be one of {', '.join(EPSILON_SCHEDULES)}, "
                f"got {self.kind!r}"
            )
        for key, value in (("epsilon_start", self.start), ("epsilon_end", self.end)):
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"learner.{key} must be in [0, 1], got {value!r}")
        if self.decay_episodes < 0:
            raise ConfigError(
                f"learner.epsilon_decay_episodes must be >= 0, got {self.decay_episodes!r}"
            )
        if self.kind == "exponential" and min(self.start, self.end) <= 0.0:
            raise ConfigError("learner: an exponential epsilon schedule needs start and end > 0")

    def __call__(self, episode: int) -> float:
        """Epsilon for 0-based ``episode``."""
        if self.kind == "constant" or self.decay_episodes == 0:
            return self.start if self.kind == "constant" else self.end
        frac = min(episode / self.decay_episodes, 1.0)
        if self.kind == "linear":
            return self.start + (self.end - self.start) * frac
        return self.start * (self.end / self.start) ** frac

    def values(self, first: int, count: int) -> np.ndarray:
        """float64[count]: epsilon for episodes ``first .. first + count - 1``."""
        return np.array([self(first + i) for i in range(count)], dtype=np.float64)


def choose_macro(
    q_row: np.ndarray,
    epsilon: float,
    rng: np.random.Generator,
    visits_row: np.ndarray | None = None,
    ucb_c: float = 0.0,
) -> int:
    """Epsilon-greedy over one Q row, random among ties (the compiled path mirrors this).

    With ``ucb_c > 0`` (and ``visits_row``) the greedy step maximises the UCB1 score
    ``Q(s, b) + ucb_c sqrt(ln N(s) / N(s, b))`` instead of ``Q(s, b)``, an untried macro first.
    """
    n = len(q_row)
    if epsilon > 0.0 and rng.random() < epsilon:
        return min(int(rng.random() * n), n - 1)
    scores = q_row if ucb_c <= 0.0 or visits_row is None else ucb_scores(q_row, visits_row, ucb_c)
    best = scores.max()
    ties = np.flatnonzero(scores == best)
    if len(ties) == 1:
        return int(ties[0])
    return int(ties[min(int(rng.random() * len(ties)), len(ties) - 1)])


def ucb_scores(q_row: np.ndarray, visits_row: np.ndarray, ucb_c: float) -> np.ndarray:
    """UCB1 scores of one state's macros: ``Q + c sqrt(ln N(s) / N(s, b))``, +inf if untried.

    ``ln N(s)`` is taken once with :func:`math.log` (the compiled path uses the same libm call;
    the division and square root are correctly rounded everywhere), so both paths agree to the bit.
    """
    total = int(visits_row.sum())
    log_total = math.log(total) if total > 1 else 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        bonus = ucb_c * np.sqrt(log_total / visits_row.astype(np.float64))
    scores = q_row + bonus
    scores[visits_row == 0] = np.inf
    return scores


class TabularLearner:
    """Q-table over (state, macro) with visit counts; the shared half of every learner.

    Subclasses implement :meth:`observe` (called after every decision, in order) and
    :meth:`end_episode` (called once with the episode's decisions).
    """

    #: Average only each episode's first visit of a pair (Monte Carlo's option).
    first_visit: bool = False

    def __init__(
        self,
        *,
        n_states: int,
        n_macros: int,
        gamma: float,
        epsilon_start: float,
        epsilon_end: float,
        epsilon_decay_episodes: int,
        epsilon_schedule: str,
        initial_q: float = 0.0,
        ucb_c: float = 0.0,
        exploration: str = "epsilon_greedy",
    ) -> None:
        if not 0.0 < gamma <= 1.0:
            raise ConfigError(f"learner.gamma must be in (0, 1], got {gamma!r}")
        if n_states <= 0 or n_macros <= 0:
            raise ConfigError(
                f"learner needs n_states and n_macros > 0, got {n_states}, {n_macros}"
            )
        self.gamma = float(gamma)
        self.epsilon = EpsilonSchedule(
            float(epsilon_start), float(epsilon_end), int(epsilon_decay_episodes), epsilon_schedule
        )
        if not ucb_c >= 0.0:
            raise ConfigError(f"learner.ucb_c must be >= 0 (0: no UCB bonus), got {ucb_c!r}")
        self.ucb_c = float(ucb_c)
        if exploration not in EXPLORATION_MODES:
            raise ConfigError(
                f"learner.exploration must be one of {', '.join(EXPLORATION_MODES)}, "
                f"got {exploration!r}"
            )
        self.exploration = exploration
        self._episode_choices: dict[int, int] = {}
        self._deviated = False
        self.initial_q = float(initial_q)
        self.q = np.full((n_states, n_macros), self.initial_q, dtype=np.float64)
        self.visits = np.zeros((n_states, n_macros), dtype=np.int64)
        self.tilings = 1
        self.n_tile_states = n_states

    @property
    def n_states(self) -> int:
        """Rows of the Q-table (``tilings x n_tile_states`` over several grids)."""
        return self.q.shape[0]

    def use_tilings(self, tilings: int, n_tile_states: int) -> None:
        """Learn over ``tilings`` offset grids of ``n_tile_states`` cells (tile coding).

        The Q-table stacks one table per grid (its rows are ``t * n_tile_states + cell``), a
        state is the code of its T cells (:class:`~macrolab.execution.discretisers.GridDiscretiser`),
        ``Q(state, b)`` is the mean of the T tables' values and every update moves each of the
        T entries towards the same target, as its own estimate (each table is Eq. 8 for
        Monte Carlo). First-visit averaging and UCB need a single grid.
        """
        if tilings == 1:
            return
        if self.q.shape[0] != tilings * n_tile_states:
            raise ValueError(
                f"a learner over {tilings} tilings of {n_tile_states} cells needs "
                f"{tilings * n_tile_states} rows, it has {self.q.shape[0]}"
            )
        if self.ucb_c > 0.0:
            raise ConfigError("learner.ucb_c needs a single grid (discretiser.tilings: 1)")
        if self.first_visit:
            raise ConfigError("learner.first_visit needs a single grid (discretiser.tilings: 1)")
        self.tilings = int(tilings)
        self.n_tile_states = int(n_tile_states)

    def rows(self, state: int) -> list[int]:
        """The Q-table rows of ``state``: one per tiling."""
        if self.tilings == 1:
            return [state]
        n = self.n_tile_states
        return [t * n + (state // n**t) % n for t in range(self.tilings)]

    def values(self, state: int) -> np.ndarray:
        """Q(state, .): the row, or the mean of the tilings' rows (summed in tiling order)."""
        if self.tilings == 1:
            return self.q[state]
        rows = self.rows(state)
        total = self.q[rows[0]].copy()
        for row in rows[1:]:
            total += self.q[row]
        return total / self.tilings

    @property
    def n_macros(self) -> int:
        return self.q.shape[1]

    def start_episode(self) -> None:
        """Called before each training episode (clears the per-episode choices)."""
        self._episode_choices.clear()
        self._deviated = False

    def choose(self, state: int, rng: np.random.Generator, epsilon: float) -> int:
        """The macro to run in ``state`` during training (see :data:`EXPLORATION_MODES`).

        ``epsilon_greedy``: every decision explores with probability epsilon (on UCB scores
        when ``ucb_c > 0``). ``one_state_per_episode``: an episode explores in at most one
        state: on entering a state not yet seen in this episode, while no state has explored,
        it explores with probability epsilon (a random macro); every state keeps the macro it
        was given for the rest of the episode, so the returns measure a change of the policy
        in one whole state, not of one decision.
        """
        visits = self.visits[state] if self.tilings == 1 else None
        if self.exploration == "epsilon_greedy":
            return choose_macro(self.values(state), epsilon, rng, visits, self.ucb_c)
        key = state % self.n_tile_states  # over several grids: the first grid's cell
        chosen = self._episode_choices.get(key)
        if chosen is not None:
            return chosen
        n = self.n_macros
        if not self._deviated and epsilon > 0.0 and rng.random() < epsilon:
            chosen = min(int(rng.random() * n), n - 1)
            self._deviated = True
        else:
            chosen = choose_macro(self.values(state), 0.0, rng, visits, self.ucb_c)
        self._episode_choices[key] = chosen
        return chosen

    def greedy(self, state: int, rng: np.random.Generator) -> int:
        """The greedy macro on Q alone, no exploration bonus (ties broken at random)."""
        return choose_macro(self.values(state), 0.0, rng)

    def observe(self, decision: Decision) -> None:
        """Called after each decision, before the next is chosen."""

    def move_towards(self, state: int, macro: int, target: float) -> None:
        """The update every learner shares: each tiling's entry of (``state``, ``macro``)
        counts one more visit and moves towards ``target`` by :meth:`increment`."""
        for row in self.rows(state):
            self.visits[row, macro] += 1
            self.q[row, macro] += self.increment(
                target - self.q[row, macro], self.visits[row, macro]
            )

    def increment(self, error: float, n: int) -> float:
        """The learner's own step towards a target ``error`` away, at the ``n``-th visit."""
        raise NotImplementedError

    def end_episode(self, decisions: list[Decision]) -> None:
        """Called once when an episode ends, with all its decisions in order."""

    def state_dict(self) -> dict[str, np.ndarray]:
        """The arrays a checkpoint must keep to continue learning exactly."""
        return {"q": self.q.copy(), "visits": self.visits.copy()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`."""
        q, visits = np.asarray(state["q"]), np.asarray(state["visits"])
        if q.shape != self.q.shape:
            raise ValueError(f"Q-table shape {q.shape} does not match {self.q.shape}")
        self.q[...] = q
        self.visits[...] = visits

    def compiled_parameters(self) -> tuple[int, float, float, bool]:
        """(kind code, gamma, alpha, first_visit) for the compiled path, which runs the update
        the code names (:data:`MONTE_CARLO` or :data:`Q_LEARNING`); alpha is Monte Carlo's
        constant step, 0.0 for the plain average."""
        raise NotImplementedError


#: Learner kind codes used by the compiled path.
MONTE_CARLO = 0
Q_LEARNING = 1


@register("learner", "monte_carlo")
class MonteCarlo(TabularLearner):
    """Monte Carlo control, the paper's Eq. 8: Q(s, b) = average of the returns after (s, b).

    Args:
        first_visit: average only the return after the first visit of (s, b) in each episode
            (default: every visit).
        step_size: None (default) keeps Q the plain average of all returns, Eq. 8; a number
            alpha in (0, 1] makes it a recency-weighted average (constant-alpha Monte Carlo),
            which forgets the returns of early, exploratory policies. The step is
            max(alpha, 1/N): the plain average for the first 1/alpha returns, so a macro's
            first return replaces ``initial_q`` instead of being shrunk towards it.
        gamma: discount per tick; returns discount by the ticks each macro took (gamma^tau).
            The paper's episodic task is undiscounted (1.0).
        epsilon_start, epsilon_end, epsilon_decay_episodes, epsilon_schedule: exploration.
        exploration, ucb_c: where an episode explores and UCB1 (:meth:`TabularLearner.choose`).
    """

    def __init__(
        self,
        *,
        n_states: int,
        n_macros: int,
        first_visit: bool = False,
        step_size: float | None = None,
        gamma: float = 1.0,
        epsilon_start: float = 0.3,
        epsilon_end: float = 0.0,
        epsilon_decay_episodes: int = 6000,
        epsilon_schedule: str = "linear",
        initial_q: float = 0.0,
        ucb_c: float = 0.0,
        exploration: str = "epsilon_greedy",
    ) -> None:
        super().__init__(
            n_states=n_states,
            n_macros=n_macros,
            gamma=gamma,
            epsilon_start=epsilon_start,
            epsilon_end=epsilon_end,
            epsilon_decay_episodes=epsilon_decay_episodes,
            epsilon_schedule=epsilon_schedule,
            initial_q=initial_q,
            ucb_c=ucb_c,
            exploration=exploration,
        )
        self.first_visit = bool(first_visit)
        if step_size is not None and not 0.0 < step_size <= 1.0:
            raise ConfigError(f"learner.step_size must be null or in (0, 1], got {step_size!r}")
        self.step_size = None if step_size is None else float(step_size)

    def end_episode(self, decisions: list[Decision]) -> None:
        """Update Q towards each decision's return, walking the episode backwards."""
        first = _first_visit_flags(decisions) if self.first_visit else None
        ret = 0.0
        for j in range(len(decisions) - 1, -1, -1):
            d = decisions[j]
            ret = d.reward + (self.gamma**d.ticks) * ret
            if first is not None and not first[j]:
                continue
            self.move_towards(d.state, d.macro, ret)

    def increment(self, error: float, n: int) -> float:
        """Eq. 8's incremental mean, ``error / n`` (also constant-alpha MC's first 1/alpha
        returns), then the constant step ``alpha error``."""
        if self.step_size is not None and self.step_size * n > 1.0:
            return self.step_size * error
        return error / n

    def compiled_parameters(self) -> tuple[int, float, float, bool]:
        return MONTE_CARLO, self.gamma, self.step_size or 0.0, self.first_visit


def _first_visit_flags(decisions: list[Decision]) -> list[bool]:
    seen: set[tuple[int, int]] = set()
    flags = []
    for d in decisions:
        pair = (d.state, d.macro)
        flags.append(pair not in seen)
        seen.add(pair)
    return flags


@register("learner", "q_learning")
class SMDPQLearning(TabularLearner):
    """SMDP Q-learning over macros: Q += alpha [R + gamma^tau max Q(s', .) - Q].

    Args:
        alpha: step size.
        gamma: discount per tick; a macro that took tau ticks discounts the next value by
            gamma^tau, and its own reward R is discounted over its ticks.
        epsilon_start, epsilon_end, epsilon_decay_episodes, epsilon_schedule: exploration.
        exploration, ucb_c: where an episode explores and UCB1 (:meth:`TabularLearner.choose`).
    """

    def __init__(
        self,
        *,
        n_states: int,
        n_macros: int,
        alpha: float = 0.1,
        gamma: float = 0.999,
        epsilon_start: float = 0.3,
        epsilon_end: float = 0.0,
        epsilon_decay_episodes: int = 6000,
        epsilon_schedule: str = "linear",
        initial_q: float = 0.0,
        ucb_c: float = 0.0,
        exploration: str = "epsilon_greedy",
    ) -> None:
        super().__init__(
            n_states=n_states,
            n_macros=n_macros,
            gamma=gamma,
            epsilon_start=epsilon_start,
            epsilon_end=epsilon_end,
            epsilon_decay_episodes=epsilon_decay_episodes,
            epsilon_schedule=epsilon_schedule,
            initial_q=initial_q,
            ucb_c=ucb_c,
            exploration=exploration,
        )
        if not 0.0 < alpha <= 1.0:
            raise ConfigError(f"learner.alpha must be in (0, 1], got {alpha!r}")
        self.alpha = float(alpha)

    def observe(self, decision: Decision) -> None:
        d = decision
        target = d.reward
        if not d.terminal:
            target += (self.gamma**d.ticks) * self.values(d.next_state).max()
        self.move_towards(d.state, d.macro, target)

    def increment(self, error: float, n: int) -> float:
        """The constant step ``alpha error``."""
        return self.alpha * error

    def compiled_parameters(self) -> tuple[int, float, float, bool]:
        return Q_LEARNING, self.gamma, self.alpha, False
