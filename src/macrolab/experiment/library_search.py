"""The searches over macro sequences, by their former name (the docs and tests cite it).

They live in :mod:`macrolab.execution.library_search`, below both training (the guide of guided
episodes) and the experiment (what a library allows); import them from there.
"""

from macrolab.execution.library_search import (
    SearchResult,
    beam_search_section_time,
    best_beam_search,
    cell_search_section_time,
    learner_state_code,
    library_allows,
)

__all__ = [
    "SearchResult",
    "beam_search_section_time",
    "best_beam_search",
    "cell_search_section_time",
    "learner_state_code",
    "library_allows",
]
