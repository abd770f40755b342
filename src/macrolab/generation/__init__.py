"""The Macro-Action Generation Stage (paper section 3.2, Eq. 1-7).

Primitive actions (:mod:`.primitive_csv`) -> candidates, every short span within a race
(:mod:`.candidates`, Eq. 2) -> K representatives chosen by a selector (:mod:`.selectors`,
Maximin Eq. 5-7) over a distance (:mod:`.distances`, Diff Eq. 4) -> a macro library file
(:mod:`.library`) and a Fig. 4 figure (:mod:`.figures`). :func:`.stage.generate_library` runs
it all in one call; ``macrolab-generate`` runs it from a CSV. See ``docs/generation.md``.
"""
