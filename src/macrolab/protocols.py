"""The protocol of each component kind: what a built-in or a plugin component must provide.

Each kind is a :class:`typing.Protocol` written from what macrolab's stages actually call (the
Macro-Action Generation Stage in :mod:`macrolab.generation.stage`, training and evaluation in
:mod:`macrolab.execution.training` and :mod:`macrolab.execution.executor`). A component is
registered with ``@macrolab.registry.register(kind, name)`` and built by
``macrolab.registry.build(kind, config_node, **context)``: its factory (usually the class)
takes the config node's keys as keyword arguments, plus the context values of
:data:`CONTEXT_PARAMETERS` that it names in its signature.

Optional *compiled-path hooks* (numba) are listed with each kind. A component without them
still works everywhere through the generic Python path; with them it runs as fast as the
built-ins. For a plugin the easy way to satisfy a protocol is to subclass the built-in base
(:class:`macrolab.generation.distances.Distance`, :class:`macrolab.execution.learners.TabularLearner`,
:class:`macrolab.execution.discretisers.GridDiscretiser`), and the easy way to test it is with
the conformance checks at the end of this module (``check_distance``, ``check_selector``, ...),
which the built-ins pass too.

The protocols are ``runtime_checkable``, so ``isinstance(obj, Distance)`` tests the methods'
presence (not their signatures: the conformance checks call them).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from macrolab.registry import CONTEXT_PARAMETERS

if TYPE_CHECKING:
    import gymnasium as gym

    from macrolab.generation.candidates import Candidates
    from macrolab.generation.distances import Spans
    from macrolab.primitives import Primitives
    from macrolab.simulators.base import (
        CarSimulator,
        ExploringStartSimulator,
        LappingSimulator,
        TickingSimulator,
        TrackedSimulator,
        TrackSimulator,
    )


#: ``info`` keys every simulator step must report (the executor, rewards and metrics read them).
REQUIRED_INFO_KEYS: tuple[str, ...] = ("progress_m", "finished", "off_track", "section_time_s")
#: ``info`` keys recorded into evaluation paths and figures (NaN when missing).
PATH_INFO_KEYS: tuple[str, ...] = ("x", "y", "lateral_m", "speed_mps")


# --- simulator ------------------------------------------------------------------------------


@runtime_checkable
class Simulator(Protocol):
    """A ``gymnasium.Env`` that moves a character one tick per ``step``.

    Built from ``conf/simulator/<name>.yaml``. What the rest of macrolab relies on:

    - ``action_space``: a ``Box`` with one entry per movement, in ``movement_names`` order; an
      action is the movement vector held for **one tick** (``tick_ms``, normally 20 ms). For
      driving: ``("steer", "accel", "brake")``, steer in [-1, 1] positive left, pedals in
      [0, 1], 0 = no input (:data:`macrolab.units.DRIVING_MOVEMENTS`). Macro libraries are
      matched to ``movement_names`` by name, in any order.
    - ``observation_space``: a flat ``Box`` whose columns are named by ``feature_names``
      (discretisers pick features by these names, e.g. ``progress_m``, ``lateral_m``).
    - ``reset(seed=...)`` reproducible from the seed; ``step`` the gymnasium 5-tuple. The
      simulator's own reward is ignored (a :class:`Reward` computes it).
    - ``info`` after ``reset`` and every ``step``: :data:`REQUIRED_INFO_KEYS` (``progress_m``:
      metres along the track from the section start; ``finished``: the section end has been
      crossed; ``off_track``: the car is off the track; ``section_time_s``: the interpolated
      crossing time once finished, else ``None``) and, for paths and figures,
      :data:`PATH_INFO_KEYS` in metres / m/s (y up, lateral offset positive to the left).
      Optional: ``distance_m`` (cumulative along the track, never wrapping, preferred by
      rewards over laps). The built-ins also report ``track_position_m``, ``lap_times_s``,
      ``time_s``, ``status``, ``heading_rad`` and ``off_track_events`` (see
      ``docs/simulators.md``).
    - ``terminated`` when finished (or off track, if the simulator ends episodes there);
      ``truncated`` on its own time limit.

    Compiled-path hook: training runs numba end to end (``training.path=auto``) only when the
    simulator has ``compiled_model()`` (a dict of arrays for the built-in bicycle model's
    compiled step, :mod:`macrolab.simulators.track_driving.compiled`; only ``track_driving``
    has one, and it must be noise-free), the discretiser is a ``GridDiscretiser``, the reward a
    ``SectionTimeReward``, the learner a ``TabularLearner`` of a compiled kind, none of them a
    subclass from outside macrolab that overrides a method, and the movements are exactly
    ``steer, accel, brake`` (see
    ``macrolab.execution.compiled.unsupported_reason``). Anything else runs the generic
    executor, with the same semantics, one ``step`` per tick: a plugin simulator needs
    nothing beyond this protocol.
    """

    movement_names: tuple[str, ...]
    feature_names: tuple[str, ...]
    tick_ms: int
    action_space: Any
    observation_space: Any

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]: ...

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]: ...

    def close(self) -> None: ...


#: A simulator's optional members, checked with isinstance on ``env.unwrapped``: defined in
#: :mod:`macrolab.simulators.base` (the demonstrations layer below reads them there) and
#: re-exported here on first use (importing them here loads every built-in simulator):
#: ``TrackedSimulator`` (``track``), ``TrackSimulator`` (``track`` and the section's
#: ``section_length_m``; the main job needs one), ``TickingSimulator`` (``tick_ms``),
#: ``LappingSimulator`` (``laps``), ``CarSimulator`` (``car``), ``ExploringStartSimulator``
#: (``sample_start`` and the ``start_pose`` reset option; ``training.exploring_starts`` needs it).
SIMULATOR_MEMBERS: tuple[str, ...] = (
    "CarSimulator",
    "ExploringStartSimulator",
    "LappingSimulator",
    "TickingSimulator",
    "TrackSimulator",
    "TrackedSimulator",
)


def __getattr__(name: str) -> Any:
    """The simulator's optional protocols of :data:`SIMULATOR_MEMBERS`, imported when asked."""
    if name in SIMULATOR_MEMBERS:
        from macrolab.simulators import base

        return vars(base)[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# --- demonstrator ---------------------------------------------------------------------------


@runtime_checkable
class Demonstrator(Protocol):
    """Drives the simulator like a person (or reads what one drove): the demonstration.

    Built from ``conf/demonstrator/<name>.yaml`` with no context, then called once by the
    Primitive Action Collector (:func:`macrolab.demonstrations.collect.collect_demonstrations`)::

        demonstrate(make_env, *, seed, previous=(), on_race=None, progress=True)
            -> DemoSet | Primitives

    ``make_env(laps)`` builds the configured simulator driving ``laps`` whole laps per episode
    (one episode = one race); wrap it in
    :class:`~macrolab.demonstrations.recording.RecordingWrapper` to log ticks. ``seed`` makes
    the demonstration reproducible (derive per-race seeds from it). ``previous`` holds races
    already recorded by an interrupted run: drive only the missing ones. Call
    ``on_race(races_so_far)`` after each race so the caller saves as it goes. Return a
    :class:`~macrolab.demonstrations.demofile.DemoSet` (tick logs, segmented into primitives
    by the collector) or, for a source that already holds primitives, a
    :class:`~macrolab.primitives.Primitives`. Show progress with tqdm when ``progress``.
    """

    def demonstrate(
        self,
        make_env: Callable[[int], Any],
        *,
        seed: int,
        previous: Any = (),
        on_race: Callable[[list[Any]], None] | None = None,
        progress: bool = True,
    ) -> Any: ...


# --- distance -------------------------------------------------------------------------------


@runtime_checkable
class Distance(Protocol):
    """A dissimilarity between macros given in run-length form (the paper's Diff, Eq. 4).

    Built from ``conf/distance/<name>.yaml`` with no context. A macro is ``movements
    float32[n, M]`` held for ``duration_ms int64[n]``; candidates reach a distance as
    :class:`~macrolab.generation.distances.Spans` (shared run-length arrays plus ``start``,
    ``stop`` int64[N] spans, never copies). Values are float64, >= 0, 0 between identical
    macros, symmetric. Maximin's 2-approximation of the k-center radius needs the triangle
    inequality too (``diff`` has it; DTW does not).

    - ``pair``: the distance between two macros.
    - ``one_to_all(spans, i)``: float64[N], from span ``i`` to every span (Maximin calls it
      K - 1 times: it must be fast).
    - ``matrix(spans, dtype=, progress=)``: the symmetric N x N matrix (``kmedoids``).
    - ``fill_row(spans, i, first, out)``: ``out[j]`` for ``j >= first`` (what the other two are
      built on in the base class).

    Compiled-path hook: subclass :class:`macrolab.generation.distances.Distance` and set
    ``pair_kernel`` to a ``numba.njit`` function with ``pair``'s signature: the base class then
    runs ``one_to_all`` and ``matrix`` as compiled loops. Without it, implement ``pair`` (and
    ``fill_row`` if a library gives you a faster batch) in Python.
    """

    def pair(
        self,
        a_movements: np.ndarray,
        a_duration_ms: np.ndarray,
        b_movements: np.ndarray,
        b_duration_ms: np.ndarray,
    ) -> float: ...

    def fill_row(self, spans: Spans, i: int, first: int, out: np.ndarray) -> None: ...

    def one_to_all(self, spans: Spans, i: int) -> np.ndarray: ...

    def matrix(self, spans: Spans, *, dtype: Any = ..., progress: bool = ...) -> np.ndarray: ...


@runtime_checkable
class NearestUpdatingDistance(Protocol):
    """A :class:`Distance` with its own Maximin step (optional; the base class has one):
    ``update_nearest(spans, i, nearest)`` sets ``nearest = min(nearest, one_to_all(spans, i))``
    in place, exactly."""

    def update_nearest(self, spans: Spans, i: int, nearest: np.ndarray) -> None: ...


@runtime_checkable
class MaximinStepDistance(Protocol):
    """A :class:`Distance` that runs a whole pruned Maximin step (optional; ``diff``'s):
    ``maximin_step(spans, chosen, step, nearest, owner, taken)`` folds ``chosen[step]`` into
    ``nearest`` and ``owner`` and returns the next pick."""

    def maximin_step(
        self,
        spans: Spans,
        chosen: np.ndarray,
        step: int,
        nearest: np.ndarray,
        owner: np.ndarray,
        taken: np.ndarray,
    ) -> int: ...


# --- selector -------------------------------------------------------------------------------


@runtime_checkable
class Selector(Protocol):
    """Chooses the K representative macros among the candidates (the paper's Eq. 5-7).

    Built from ``conf/selector/<name>.yaml`` with no context, then called once::

        select(primitives, candidates, distance, k, rng) -> int64[k]

    ``primitives``: :class:`~macrolab.primitives.Primitives` (struct of arrays);
    ``candidates``: :class:`~macrolab.generation.candidates.Candidates` (index spans, in the
    documented generation order); ``distance``: a built :class:`Distance`; ``k``:
    eps_Macro-Action (> 0; refuse ``k > len(candidates)`` with one line, e.g. via
    :func:`macrolab.generation.selectors.check_k`); ``rng``: a ``numpy.random.Generator`` from
    the run's seed, the only source of randomness allowed (same seed, same selection).
    Returns K distinct candidate indices in selection order.

    Optional: ``last_info: dict`` set by ``select`` (numbers worth keeping, e.g. a loss or a
    sample size); the generation stage writes it into the macro library's metadata.
    """

    def select(
        self,
        primitives: Primitives,
        candidates: Candidates,
        distance: Distance,
        k: int,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray: ...


@runtime_checkable
class InformingSelector(Protocol):
    """A :class:`Selector` that keeps ``last_info`` (optional): written into the library."""

    last_info: dict[str, Any]


@runtime_checkable
class SeededSelector(Protocol):
    """A :class:`Selector` that says whether it draws from ``rng`` (optional; one that does
    not, e.g. ``maximin``, makes one library for every seed)."""

    uses_rng: bool


# --- discretiser ----------------------------------------------------------------------------


@runtime_checkable
class Discretiser(Protocol):
    """Maps a simulator observation to a state index in ``range(n_states)``.

    Built from ``conf/discretiser/<name>.yaml`` with context ``feature_names`` (the
    simulator's observation column names): pick features by name and refuse an unknown one
    with one line listing the names. ``n_states`` sizes the learner's Q-table (read after any
    fit). ``__call__`` runs once per macro decision.

    Optional: ``describe(state) -> dict`` (a readable state for reports) and ``spec() -> dict``
    (plain JSON-able values written beside the Q-table and into checkpoints); ``tilings`` and
    ``n_tile_states`` (tile coding: the state is a code of ``tilings`` cells of
    ``n_tile_states`` each, and the learner's Q-table gets ``tilings x n_tile_states`` rows
    instead of ``n_states``; see ``GridDiscretiser``).

    Compiled-path hook: be an instance of
    :class:`macrolab.execution.discretisers.GridDiscretiser` (a product grid over named
    features; the compiled loop reads ``grid_arrays()``); any other discretiser runs on the
    generic path.
    """

    n_states: int

    def __call__(self, observation: np.ndarray) -> int: ...


@runtime_checkable
class FittedDiscretiser(Discretiser, Protocol):
    """A discretiser fitted on sample observations before training (e.g. ``quantile``).

    Training calls ``fit(samples)`` when ``needs_fit`` is true, with ``samples[name]`` a float
    array per feature, rows aligned across features: per-tick values from the demonstration
    file ``demonstrations`` when set, else the observations at decision points of
    ``fit_episodes`` episodes of random macros. ``features`` names the features it needs;
    ``feature_names`` is the simulator's full list. Training currently reads the feature names
    to load from a demonstration file from ``fitted_bins`` (a mapping keyed by feature name).
    ``spec()`` / ``load_spec(spec)`` save and restore the fitted state, so a resumed run maps
    states identically.
    """

    needs_fit: bool
    demonstrations: str | None
    fit_episodes: int
    features: tuple[str, ...]
    feature_names: tuple[str, ...]

    def fit(self, samples: Mapping[str, np.ndarray]) -> None: ...

    def spec(self) -> dict[str, Any]: ...

    def load_spec(self, spec: Mapping[str, Any]) -> None: ...


@runtime_checkable
class TiledDiscretiser(Discretiser, Protocol):
    """A :class:`Discretiser` with tile coding (optional): a state is a code of ``tilings``
    cells of ``n_tile_states`` each."""

    tilings: int
    n_tile_states: int


@runtime_checkable
class FeatureDiscretiser(Discretiser, Protocol):
    """A :class:`Discretiser` that names the features it reads (optional): shown in
    ``macrolab-train``'s summary."""

    features: tuple[str, ...]


@runtime_checkable
class KindDiscretiser(Discretiser, Protocol):
    """A :class:`Discretiser` that names its kind (optional, e.g. ``grid``): written into the
    policy model's description (else its class name)."""

    kind: str


@runtime_checkable
class SpecifiedDiscretiser(Discretiser, Protocol):
    """A :class:`Discretiser` with ``spec()`` (optional): plain JSON-able values written
    beside the Q-table and into checkpoints."""

    def spec(self) -> dict[str, Any]: ...


# --- reward ---------------------------------------------------------------------------------


@runtime_checkable
class Reward(Protocol):
    """The Reward Collector: a per-tick reward, summed (discounted) over each macro.

    Built from ``conf/reward/<name>.yaml`` with no context. ``reset(observation, info)`` at
    the start of every episode; ``__call__(observation, action, info, terminated, truncated)
    -> float`` after every tick, from the observation and the simulator's ``info`` (see
    :class:`Simulator`); the simulator's own reward is not used.

    Compiled-path hook: be an instance of :class:`macrolab.execution.rewards.SectionTimeReward`,
    whose ``compiled_parameters() -> float64[6]`` (time cost per tick, progress per m,
    off-track penalty, finish bonus, cost per unfinished m, timeout penalty) the compiled loop
    evaluates; anything else runs on the
    generic path. Optional attributes
    ``time_cost_per_s`` and ``off_track_penalty`` let training warn when a crash can pay.
    """

    def reset(self, observation: np.ndarray, info: Mapping[str, Any]) -> None: ...

    def __call__(
        self,
        observation: np.ndarray,
        action: np.ndarray,
        info: Mapping[str, Any],
        terminated: bool,
        truncated: bool,
    ) -> float: ...


@runtime_checkable
class CrashCostReward(Reward, Protocol):
    """A :class:`Reward` that says what a second and a crash cost (optional): training warns
    when a crash can pay."""

    time_cost_per_s: float
    off_track_penalty: float


# --- learner --------------------------------------------------------------------------------


class EpsilonSchedule(Protocol):
    """Exploration rate per episode (``learner.epsilon``)."""

    def __call__(self, episode: int) -> float: ...

    def values(self, first: int, count: int) -> np.ndarray: ...


@dataclass(frozen=True)
class Decision:
    """One macro decision: state, macro, reward over its ticks, ticks elapsed, next state.

    ``reward`` is discounted inside the macro by the learner's gamma (the plain sum when gamma
    is 1); ``terminal`` is True when the episode terminated (finished or left the track) during
    the macro, so nothing is bootstrapped from ``next_state``; ``truncated`` when it was cut by
    the time limit. (Here, with the protocol it is part of, so that every layer can import it;
    :mod:`macrolab.execution.learners` re-exports it.)
    """

    state: int
    macro: int
    reward: float
    ticks: int
    next_state: int
    terminal: bool
    truncated: bool = False


@runtime_checkable
class Learner(Protocol):
    """The Policy Generator: a Q-table over (state, macro), updated per SMDP decision.

    Built from ``conf/learner/<name>.yaml`` with context ``n_states`` and ``n_macros``
    (keyword arguments). Training calls, per episode: ``choose(state, rng, epsilon)`` at every
    decision, ``observe(decision)`` after it (a
    :class:`Decision`: state, macro, reward over the macro's
    ticks discounted by ``gamma``, ticks elapsed, next state, terminal, truncated), and
    ``end_episode(decisions)`` once. Evaluation calls ``greedy(state, rng)``. ``q`` and
    ``visits`` are the (n_states, n_macros) arrays reported and saved; ``state_dict()`` /
    ``load_state_dict()`` checkpoint them exactly. Draw randomness only from the ``rng`` given
    (a ``numpy.random.Generator``), so a run repeats from its seed. Optional:
    ``start_episode()``, called before each training episode (per-episode exploration state).

    Compiled-path hook: subclass :class:`macrolab.execution.learners.TabularLearner` and
    return ``compiled_parameters() -> (kind code, gamma, alpha, first_visit)`` with a kind code
    the compiled loop implements (Monte Carlo or Q-learning); other learners run on the generic
    path.
    """

    gamma: float
    epsilon: EpsilonSchedule
    q: np.ndarray
    visits: np.ndarray

    def choose(self, state: int, rng: np.random.Generator, epsilon: float) -> int: ...

    def greedy(self, state: int, rng: np.random.Generator) -> int: ...

    def observe(self, decision: Decision) -> None: ...

    def end_episode(self, decisions: list[Decision]) -> None: ...

    def state_dict(self) -> dict[str, np.ndarray]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@runtime_checkable
class EpisodeStartLearner(Protocol):
    """A :class:`Learner` with ``start_episode()`` (optional), called before each training
    episode (per-episode exploration state)."""

    def start_episode(self) -> None: ...


@runtime_checkable
class Callback(Protocol):
    """A training callback: subclass :class:`macrolab.execution.callbacks.TrainingCallback`
    (its hooks, their order and when the loop calls them are documented there)."""

    def on_training_start(self, state: Any) -> None: ...

    def on_episode_end(self, metrics: Any) -> None: ...

    def on_evaluation(self, evaluation: Any) -> None: ...

    def on_training_end(self, state: Any) -> None: ...


#: The protocol of each kind.
PROTOCOLS: dict[str, type] = {
    "simulator": Simulator,
    "demonstrator": Demonstrator,
    "distance": Distance,
    "selector": Selector,
    "discretiser": Discretiser,
    "reward": Reward,
    "learner": Learner,
    "callback": Callback,
}


# --- conformance checks (for component tests; the built-ins pass them) ---------------------


class ProtocolViolation(AssertionError):
    """A component does not do what its kind's protocol says (raised by the ``check_*``)."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ProtocolViolation(message)


def plugin_checked(kind: str, name: str, check: Callable[[], Any]) -> Any:
    """Run a conformance check on a plugin's component before any work, its failure in one line.

    The apps call this for every plugin component they are about to use, so a wrong signature,
    shape or range stops the run naming the component, instead of a traceback deep in training.
    """
    from macrolab.errors import MacrolabError

    try:
        return check()
    except MacrolabError:
        raise
    except Exception as error:
        lines = [line.strip() for line in str(error).splitlines() if line.strip()]
        # numba's typing errors open with the pipeline stage; the cause is a later line
        telling = [line for line in lines if line.startswith(("Cannot", "No implementation"))]
        detail = (telling or lines or [""])[0][:300]
        raise MacrolabError(
            f"{kind} {name!r} (a plugin) fails its protocol check: {type(error).__name__}: "
            f"{detail} (macrolab.protocols.check_{kind} reproduces it with the full traceback)"
        ) from error


def check_distance(
    distance: Distance, primitives: Primitives, candidates: Candidates, *, rows: int = 5
) -> None:
    """Check a distance on real candidates: shapes, dtype, >= 0, zero on self, symmetry,
    ``one_to_all`` agreeing with ``pair`` and with ``matrix`` (on up to 200 candidates)."""
    from macrolab.generation.distances import Spans

    _require(isinstance(distance, Distance), f"{type(distance).__name__} lacks Distance methods")
    spans = Spans.from_candidates(primitives, candidates)
    n = len(spans)
    _require(n >= 2, "check_distance needs at least two candidates")
    picks = np.unique(np.linspace(0, n - 1, min(rows, n)).astype(np.int64))
    for i in picks:
        row = distance.one_to_all(spans, int(i))
        _require(
            isinstance(row, np.ndarray) and row.shape == (n,) and row.dtype == np.float64,
            f"one_to_all must return float64[{n}], got {getattr(row, 'dtype', type(row))}"
            f"{getattr(row, 'shape', '')}",
        )
        _require(
            bool(np.all(np.isfinite(row)) and np.all(row >= 0)), "distances must be finite, >= 0"
        )
        _require(abs(row[i]) <= 1e-9, f"distance of candidate {i} to itself is {row[i]}, not 0")
        for j in picks:
            a, b = spans.span(int(i)), spans.span(int(j))
            forward = float(distance.pair(a[0], a[1], b[0], b[1]))
            backward = float(distance.pair(b[0], b[1], a[0], a[1]))
            _require(
                np.isclose(forward, backward, rtol=1e-6, atol=1e-9),
                f"not symmetric: d({i},{j})={forward} but d({j},{i})={backward}",
            )
            _require(
                np.isclose(forward, row[j], rtol=1e-5, atol=1e-6),
                f"pair({i},{j})={forward} disagrees with one_to_all({i})[{j}]={row[j]}",
            )
    small = candidates.subset(np.arange(min(n, 200)))
    small_spans = Spans.from_candidates(primitives, small)
    full = np.asarray(distance.matrix(small_spans, dtype=np.float64))
    m = len(small)
    _require(full.shape == (m, m), f"matrix must be {m} x {m}, got {full.shape}")
    _require(bool(np.allclose(full, full.T)), "matrix must be symmetric")
    _require(bool(np.allclose(np.diag(full), 0.0)), "matrix diagonal must be 0")
    row0 = distance.one_to_all(small_spans, 0)
    _require(
        bool(np.allclose(full[0], row0, rtol=1e-5, atol=1e-6)),
        "matrix row 0 disagrees with one_to_all(0)",
    )


def check_selector(
    selector: Selector,
    primitives: Primitives,
    candidates: Candidates,
    distance: Distance,
    k: int,
    *,
    seed: int = 0,
) -> np.ndarray:
    """Check a selector: K distinct valid indices, int64, the same again from the same seed,
    and a one-line :class:`~macrolab.errors.MacrolabError` for ``k > len(candidates)``.
    Returns the selection."""
    from macrolab.errors import MacrolabError

    _require(isinstance(selector, Selector), f"{type(selector).__name__} has no select()")
    first = selector.select(primitives, candidates, distance, k, np.random.default_rng(seed))
    _require(
        isinstance(first, np.ndarray) and first.dtype == np.int64 and first.shape == (k,),
        f"select must return int64[{k}], got {getattr(first, 'dtype', type(first))}"
        f"{getattr(first, 'shape', '')}",
    )
    _require(len(np.unique(first)) == k, f"selection repeats a candidate: {first.tolist()}")
    _require(bool(np.all((first >= 0) & (first < len(candidates)))), "selection index out of range")
    again = selector.select(primitives, candidates, distance, k, np.random.default_rng(seed))
    _require(bool(np.array_equal(first, again)), "same seed, different selection")
    try:
        selector.select(
            primitives, candidates, distance, len(candidates) + 1, np.random.default_rng(seed)
        )
    except MacrolabError as error:
        _require("\n" not in str(error), "the error for k > N must be one line")
    else:
        raise ProtocolViolation("k > number of candidates must raise a MacrolabError")
    return first


def check_discretiser(discretiser: Discretiser, observations: np.ndarray) -> np.ndarray:
    """Check a (fitted) discretiser on observations ``float[n, F]``: an int state in
    ``range(n_states)`` for each, the same state for the same observation. Returns the states."""
    _require(isinstance(discretiser, Discretiser), f"{type(discretiser).__name__} lacks n_states")
    n_states = discretiser.n_states
    _require(isinstance(n_states, int | np.integer) and n_states >= 1, f"n_states={n_states!r} < 1")
    states = np.array([discretiser(np.asarray(o)) for o in observations], dtype=np.int64)
    _require(
        bool(np.all((states >= 0) & (states < n_states))),
        f"states outside range({n_states}): {sorted(set(states.tolist()) - set(range(n_states)))}",
    )
    again = np.array([discretiser(np.asarray(o)) for o in observations], dtype=np.int64)
    _require(bool(np.array_equal(states, again)), "the same observation gave different states")
    if isinstance(discretiser, SpecifiedDiscretiser):
        import json

        json.dumps(discretiser.spec())  # must be plain values (written beside the Q-table)
    return states


def check_simulator(env: gym.Env, *, steps: int = 50, seed: int = 0) -> None:
    """Check a simulator: names, spaces, info keys, one tick per step, reproducible reset."""
    base = env.unwrapped
    for attribute in ("movement_names", "feature_names", "tick_ms"):
        _require(hasattr(base, attribute), f"simulator has no {attribute!r}")
    movement_names = tuple(base.movement_names)
    feature_names = tuple(base.feature_names)
    _require(
        env.action_space.shape == (len(movement_names),),
        f"action_space shape {env.action_space.shape} != ({len(movement_names)},) movements",
    )
    _require(
        env.observation_space.shape == (len(feature_names),),
        f"observation_space shape {env.observation_space.shape} != ({len(feature_names)},) "
        "named features",
    )

    def rollout() -> list[np.ndarray]:
        observation, info = env.reset(seed=seed)
        missing = [key for key in REQUIRED_INFO_KEYS if key not in info]
        _require(not missing, f"reset info lacks {missing}")
        seen = [np.asarray(observation)]
        action = np.zeros(len(movement_names), dtype=np.float32)
        if "accel" in movement_names:
            action[movement_names.index("accel")] = 0.5
        for _ in range(steps):
            observation, _, terminated, truncated, info = env.step(action)
            missing = [key for key in REQUIRED_INFO_KEYS if key not in info]
            _require(not missing, f"step info lacks {missing}")
            _require(
                np.asarray(observation).shape == (len(feature_names),), "observation shape changed"
            )
            seen.append(np.asarray(observation))
            if terminated or truncated:
                break
        return seen

    first, second = rollout(), rollout()
    _require(
        len(first) == len(second)
        and all(np.array_equal(a, b) for a, b in zip(first, second, strict=True)),
        "reset(seed=...) then the same actions gave a different trajectory",
    )


def check_learner(
    factory: Callable[..., Learner], *, n_states: int = 4, n_macros: int = 3, seed: int = 0
) -> Learner:
    """Build a learner as training does and run a few decisions through it."""
    learner = factory(n_states=n_states, n_macros=n_macros)
    _require(isinstance(learner, Learner), f"{type(learner).__name__} lacks Learner methods")
    _require(learner.q.shape == (n_states, n_macros), f"q has shape {learner.q.shape}")
    rng = np.random.default_rng(seed)
    decisions: list[Decision] = []
    state = 0
    for step in range(6):
        macro = learner.choose(state, rng, float(learner.epsilon(0)))
        _require(0 <= macro < n_macros, f"choose returned macro {macro}")
        next_state = (state + 1) % n_states
        decision = Decision(state, macro, 1.0, 5, next_state, step == 5)
        learner.observe(decision)
        decisions.append(decision)
        state = next_state
    learner.end_episode(decisions)
    saved = learner.state_dict()
    restored = factory(n_states=n_states, n_macros=n_macros)
    restored.load_state_dict(saved)
    _require(bool(np.array_equal(restored.q, learner.q)), "load_state_dict did not restore q")
    return learner


def check_reward(reward: Reward, env: gym.Env, *, steps: int = 20, seed: int = 0) -> list[float]:
    """Run a reward over a short rollout of ``env``: a finite float every tick."""
    observation, info = env.reset(seed=seed)
    reward.reset(observation, info)
    values = []
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(steps):
        observation, _, terminated, truncated, info = env.step(action)
        value = reward(observation, action, info, terminated, truncated)
        _require(
            isinstance(value, float | np.floating) and np.isfinite(value),
            f"reward must be a finite float, got {value!r}",
        )
        values.append(float(value))
        if terminated or truncated:
            break
    return values


__all__ = [
    "CONTEXT_PARAMETERS",
    "PATH_INFO_KEYS",
    "PROTOCOLS",
    "REQUIRED_INFO_KEYS",
    "SIMULATOR_MEMBERS",
    "Callback",
    "CarSimulator",
    "Demonstrator",
    "Discretiser",
    "Distance",
    "EpsilonSchedule",
    "ExploringStartSimulator",
    "FeatureDiscretiser",
    "FittedDiscretiser",
    "KindDiscretiser",
    "LappingSimulator",
    "Learner",
    "MaximinStepDistance",
    "NearestUpdatingDistance",
    "ProtocolViolation",
    "Reward",
    "Selector",
    "Simulator",
    "TickingSimulator",
    "TrackSimulator",
    "TrackedSimulator",
    "check_discretiser",
    "check_distance",
    "check_learner",
    "check_reward",
    "check_selector",
    "check_simulator",
]
