"""``macrolab-record``: drive demonstrations and turn them into primitive actions.

    macrolab-record                                 # you drive (keyboard arrows/WASD or a gamepad)
    macrolab-record demonstrator=scripted           # the scripted human-like driver, headless
    macrolab-record demonstrator=scripted demonstrator.races=3 demonstrator.skill=0.6 seed=4
    macrolab-record demonstrator=telemetry demonstrator.path=export.csv segmentation=telemetry
    macrolab-record demonstrator=file demonstrator.path=old/demo.csv.gz segmentation=exact

Writes into the run folder (or ``output=``): ``demo.csv.gz`` (tick logs, saved after every race,
so quitting mid-race keeps the finished ones), ``primitives.csv`` (``macrolab-generate
input=...`` reads it), ``demo_race0.png`` (the paper's Fig. 3) and ``demo_summary.png``, and
prints the lap times, primitives per race, holds and macro-candidate counts.
"""

from __future__ import annotations

import sys
from pathlib import Path

from omegaconf import DictConfig

from macrolab import registry
from macrolab.apps.hydra_app import (
    INTERRUPTED_EXIT_CODE,
    hydra_app,
    remove_bookkeeping_only_run_dir,
    resolved,
)
from macrolab.config import RecordSchema, positive_number, require_keys, require_seed, schema_keys
from macrolab.errors import ConfigError, DataFileError, MacrolabError


def run(cfg: DictConfig, run_dir: Path | None) -> Path:
    """Collect, segment, write files and figures, print the summary; returns the folder."""
    from macrolab.demonstrations.collect import (
        DEMO_FILE,
        collect_demonstrations,
        existing_demo_conflict,
    )
    from macrolab.demonstrations.statistics import demo_statistics

    values = resolved(cfg)
    require_keys(values, schema_keys(RecordSchema))  # settings made without Hydra
    eps = positive_number(values, "eps_duration_ms")
    seed = values.get("seed", 0)
    require_seed(seed)
    output = values.get("output")
    out_dir = Path(output) if output else (run_dir or Path.cwd())
    # The demonstrator sets the simulator's episode keys (section, start_m, end_m, laps) aside
    # to drive whole laps; building it once as given still reports a mistake in any of them.
    registry.build("simulator", values["simulator"]).close()
    resume = values.get("resume", True)
    if not isinstance(resume, bool):
        raise ConfigError(f"resume must be true or false, got {resume!r}")
    if resume:
        conflict = existing_demo_conflict(
            out_dir, values["simulator"], values["demonstrator"], seed
        )
        if conflict is not None:
            raise DataFileError(
                out_dir / DEMO_FILE,
                f"{conflict}; record into another output= folder, or pass resume=false to "
                "replace it",
            )
    collected = collect_demonstrations(
        values["simulator"],
        values["demonstrator"],
        values.get("segmentation"),
        seed,
        out_dir,
        resume=resume,
    )
    stats = demo_statistics(collected.primitives, collected.demo, eps_duration_ms=eps)
    figures = []
    if values.get("figures", True):
        import matplotlib.pyplot as plt

        from macrolab.demonstrations.figures import plot_race_traces, plot_summary

        figures.append(out_dir / "demo_race0.png")
        plt.close(plot_race_traces(collected.primitives, 0, figures[-1]))
        figures.append(out_dir / "demo_summary.png")
        plt.close(plot_summary(collected.primitives, stats.lap_times_s, figures[-1]))
    print(f"demonstration ({values['demonstrator']['name']}, seed {seed}):")
    if collected.resumed_races:
        print(f"  resumed: {collected.resumed_races} races were already recorded")
    for line in stats.lines():
        print("  " + line)
    if collected.demo_path is not None:
        print(f"  demo file    {collected.demo_path}")
    print(f"  primitives   {collected.primitives_path}")
    for figure in figures:
        print(f"  figure       {figure}")
    print(f"next: macrolab-generate input={collected.primitives_path}")
    return out_dir


@hydra_app("record")
def main(cfg: DictConfig) -> None:
    """Hydra task: record into ``output`` or the Hydra run folder."""
    from hydra.core.hydra_config import HydraConfig

    run_dir = Path(HydraConfig.get().runtime.output_dir) if HydraConfig.initialized() else None
    try:
        run(cfg, run_dir)
    except KeyboardInterrupt:
        # Races are saved as each one finishes (atomically): what is on disk is consistent.
        output = cfg.get("output")
        demo_path = (Path(output) if output else (run_dir or Path.cwd())) / "demo.csv.gz"
        kept = _races_in(demo_path)
        if kept == 0:
            remove_bookkeeping_only_run_dir()
        where = f" in {demo_path}" if kept else ""
        # a run without output= gets a new timestamped folder each time: name the folder
        resume = (
            "the same command resumes"
            if output or not kept
            else f"add output={demo_path.parent} to the same command to resume"
        )
        print(
            f"interrupted: {kept} finished races kept{where}; {resume}",
            file=sys.stderr,
            flush=True,
        )
        raise SystemExit(INTERRUPTED_EXIT_CODE) from None


def _races_in(demo_path: Path) -> int:
    """How many races a demo file holds (0 when there is none or it cannot be read)."""
    from macrolab.demonstrations.demofile import load_demo

    if not demo_path.is_file():
        return 0
    try:
        return len(load_demo(demo_path).races)
    except MacrolabError:
        return 0


if __name__ == "__main__":
    main()
