"""The learnt greedy policy as an MLflow pyfunc model: state features in, macro index out.

``mlflow.pyfunc.load_model("runs:/<run id>/policy")`` gives a model whose ``predict`` takes the
simulator's observation features (a DataFrame with one column per name of
``env.unwrapped.feature_names``, one row per observation; the model's signature names them) and returns
the index of the macro the greedy policy runs there (int64, one per row), the same macro as
:meth:`macrolab.execution.learners.TabularLearner.greedy`. Where several macros tie on Q (for
example in a state never visited), the learner breaks the tie at random and the model takes the
lowest index, so that one observation always gives one answer. The macro library is in the
model's artifacts (``library``) to turn an index into its primitives.

Loading needs macrolab installed (the fitted discretiser is part of the model).
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from macrolab.protocols import KindDiscretiser, TiledDiscretiser

try:  # the class must derive from PythonModel for pyfunc; mlflow is a dependency of macrolab
    from mlflow.pyfunc import PythonModel
except ImportError:  # pragma: no cover - mlflow is installed with macrolab
    PythonModel = object  # type: ignore[misc,assignment]

POLICY_ARTIFACT_PATH = "policy"


# MLflow asks for type hints on predict when the class is made; it reads them as the input
# schema, and the signature given at saving says it better
with warnings.catch_warnings():
    warnings.simplefilter("ignore", UserWarning)

    class GreedyMacroPolicy(PythonModel):  # type: ignore[misc]
        """Greedy macro choice over a tabular Q (one row per tiling cell, averaged over tilings)."""

        def __init__(self, discretiser: Any, feature_names: tuple[str, ...]) -> None:
            self.discretiser = discretiser
            self.feature_names = tuple(feature_names)
            self.q: np.ndarray | None = None
            self.tilings, self.n_tile_states = _tiling(discretiser)

        def __getstate__(self) -> dict[str, Any]:
            state = dict(self.__dict__)
            state["q"] = None  # the Q-table travels as a compressed artifact, not in the pickle
            return state

        def load_context(self, context: Any) -> None:
            """Read the Q-table from the model's artifacts."""
            with np.load(context.artifacts["q_table"]) as arrays:
                self.q = np.asarray(arrays["q"], dtype=np.float64)

        def values(self, state: int) -> np.ndarray:
            """Q(state, .) as the learner computes it (the mean over the tilings' rows)."""
            assert self.q is not None, "load the model with mlflow.pyfunc.load_model"
            if self.tilings == 1:
                return self.q[state]
            n = self.n_tile_states
            total = self.q[(state % n)].copy()
            for t in range(1, self.tilings):
                total += self.q[t * n + (state // n**t) % n]
            return total / self.tilings

        # no type hints here: MLflow reads predict's hints as an input schema (the signature is given)
        def predict(self, context, model_input, params=None):  # noqa: ANN001, ANN201
            """The greedy macro index of each observation row (lowest index among ties)."""
            rows = _observations(model_input, self.feature_names)
            return np.asarray(
                [int(np.argmax(self.values(int(self.discretiser(row))))) for row in rows],
                dtype=np.int64,
            )


def _tiling(discretiser: Any) -> tuple[int, int]:
    """(tilings, cells per tiling) of a :class:`~macrolab.protocols.TiledDiscretiser`, (1, 0)
    for any other discretiser (one table; the cell count is not used then)."""
    if isinstance(discretiser, TiledDiscretiser):
        return int(discretiser.tilings), int(discretiser.n_tile_states)
    return 1, 0


def _observations(model_input: Any, feature_names: tuple[str, ...]) -> np.ndarray:
    """float64[N, F] from a DataFrame (columns by name), a mapping or an array."""
    columns = getattr(model_input, "columns", None)
    if columns is not None:
        missing = [name for name in feature_names if name not in columns]
        if missing:
            raise ValueError(
                f"policy input lacks the features {missing}; it needs {list(feature_names)}"
            )
        return model_input[list(feature_names)].to_numpy(dtype=np.float64)
    if isinstance(model_input, dict):
        return np.column_stack(
            [np.asarray(model_input[n], dtype=np.float64) for n in feature_names]
        )
    array = np.atleast_2d(np.asarray(model_input, dtype=np.float64))
    if array.shape[1] != len(feature_names):
        raise ValueError(
            f"policy input has {array.shape[1]} columns, expected {len(feature_names)}"
        )
    return array


def save_policy_model(
    folder: Path,
    *,
    q: np.ndarray,
    discretiser: Any,
    feature_names: tuple[str, ...],
    library_path: Path | None,
) -> Path:
    """Write the pyfunc model into ``folder/policy`` (MLmodel, the pickled policy, artifacts)."""
    import mlflow.pyfunc
    from mlflow.models import ModelSignature
    from mlflow.types import ColSpec, Schema, TensorSpec

    import macrolab

    staging = Path(tempfile.mkdtemp(prefix="policy-", dir=folder))
    q_path = staging / "q_table.npz"
    np.savez_compressed(q_path, q=np.asarray(q, dtype=np.float64))
    artifacts = {"q_table": str(q_path)}
    if library_path is not None:
        artifacts["library"] = str(library_path)
    description = staging / "policy.json"
    description.write_text(
        json.dumps(
            {
                "features": list(feature_names),
                "n_macros": int(q.shape[1]),
                "tilings": _tiling(discretiser)[0],
                "discretiser": discretiser.kind
                if isinstance(discretiser, KindDiscretiser)
                else type(discretiser).__name__,
            },
            indent=2,
        )  # fmt: skip
    )
    artifacts["description"] = str(description)
    signature = ModelSignature(
        inputs=Schema([ColSpec("double", name) for name in feature_names]),
        outputs=Schema([TensorSpec(np.dtype(np.int64), (-1,))]),
    )
    target = folder / POLICY_ARTIFACT_PATH
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # no bars in job logs
    pyfunc_log = logging.getLogger("mlflow.pyfunc")
    level = pyfunc_log.level
    pyfunc_log.setLevel(logging.ERROR)  # "serialized using CloudPickle": by design here
    try:
        with warnings.catch_warnings():  # "no input example": the signature is given
            warnings.simplefilter("ignore", UserWarning)
            mlflow.pyfunc.save_model(
                str(target),
                python_model=GreedyMacroPolicy(discretiser, feature_names),
                artifacts=artifacts,
                signature=signature,
                pip_requirements=[f"macrolab=={macrolab.__version__}"],  # no slow inference
            )
    finally:
        pyfunc_log.setLevel(level)
    for leftover in staging.iterdir():
        leftover.unlink()
    staging.rmdir()
    return target
