"""Fixtures for the experiment tests: real MLflow stores, created once and copied.

Creating a fresh SQLite tracking database runs MLflow's schema migrations (seconds); a test
that does not test first use gets a copy of one database migrated once per session.
"""

from __future__ import annotations

import shutil

import pytest

from macrolab.experiment.tracking import prepare_store, sqlite_uri


@pytest.fixture(scope="session")
def _template_db(tmp_path_factory):
    path = tmp_path_factory.mktemp("mlflow-template") / "mlflow.db"
    prepare_store(sqlite_uri(path), "template")
    return path


@pytest.fixture
def mlflow_uri(tmp_path, _template_db):
    """An initialised SQLite tracking store of this test's own (``sqlite:////...``)."""
    target = tmp_path / "outputs" / "mlflow.db"
    target.parent.mkdir(parents=True)
    shutil.copy(_template_db, target)
    return sqlite_uri(target)
