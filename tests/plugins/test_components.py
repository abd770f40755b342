"""``macrolab-components --params``: every component's config keys, without the context keys."""

from __future__ import annotations

from macrolab.apps import components


def test_params_lists_config_keys_and_defaults(capsys) -> None:
    assert components.main(["--kind", "learner", "--params"]) == 0
    out = capsys.readouterr().out.splitlines()
    start = next(i for i, line in enumerate(out) if line.lstrip().startswith("q_learning"))
    block = [line.strip() for line in out[start + 1 : start + 8]]
    assert "alpha = 0.1" in block
    # n_states and n_macros come from the program, not the config: not listed.
    assert not any(line.startswith(("n_states", "n_macros")) for line in out)


def test_params_marks_required_keys(capsys) -> None:
    assert components.main(["--kind", "discretiser", "--params"]) == 0
    out = [line.strip() for line in capsys.readouterr().out.splitlines()]
    assert "features (required)" in out
    assert not any(line.startswith("feature_names") for line in out)
