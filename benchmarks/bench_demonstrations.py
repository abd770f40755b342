"""Demonstrations benchmark and report: the default scripted dataset, telemetry, bad files, speed.

    .venv/bin/python benchmarks/bench_demonstrations.py [--races 10] [--out outputs/bench_demonstrations]

Prints what issue 4 asks to be reported, measured here:

1. The default dataset (``macrolab-record demonstrator=scripted``: 10 races x 2 laps of E-Track 5,
   seed 0): laps completed, lap times, primitives per race, median hold, accelerator/brake
   alternations per lap, macro candidates per race at eps_duration_ms=1500 (the paper: 2,034
   from one race), then ``macrolab-generate input=<primitives.csv>`` and the macros it selects.
2. The same race exported as a 60 Hz sim-racing telemetry CSV (other column names and scales,
   an analogue device's jitter added), imported with ``conf/telemetry/sim_racing_60hz.yaml``,
   segmented with ``segmentation=telemetry`` and generated the same way.
3. Bad files (truncated, NaN, time backwards, missing column, tick not dt): the one line each.
4. Speed: recording with the scripted driver, in ticks per second, beside the bare simulator
   stepped with a constant action in the same run (the ratio is the driver's and the recorder's
   cost), and segmentation in ticks per second.
"""

from __future__ import annotations

import argparse
import gzip
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_module

from macrolab import registry
from macrolab.config import to_container
from macrolab.demonstrations.collect import collect_demonstrations, simulator_for_laps
from macrolab.demonstrations.demofile import DemoSet, load_demo
from macrolab.demonstrations.segmentation import SegmentationOptions, segment_races
from macrolab.demonstrations.statistics import demo_statistics
from macrolab.demonstrations.telemetry import export_telemetry
from macrolab.errors import DataFileError

ROOT = Path(__file__).resolve().parents[1]


def compose_record(*overrides: str):
    with initialize_config_module(config_module="macrolab.conf", version_base="1.3"):
        return compose(config_name="record", overrides=list(overrides))


def generate(primitives_csv: Path, out: Path) -> str:
    command = [
        str(Path(sys.executable).with_name("macrolab-generate")),
        f"input={primitives_csv}",
        f"output={out}",
        "figure_file=null",
    ]
    result = subprocess.run(command, capture_output=True, text=True, cwd=out.parent, check=True)
    selected = re.search(r"selected\s+(.*)", result.stdout)
    candidates = re.search(r"candidates\s+(.*)", result.stdout)
    return f"{candidates.group(1) if candidates else '?'}; selected {selected.group(1) if selected else '?'}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--races", type=int, default=10)
    parser.add_argument("--out", type=Path, default=ROOT / "outputs" / "bench_demonstrations")
    args = parser.parse_args()
    out = args.out.resolve()

    # 1. the default dataset --------------------------------------------------------------
    cfg = compose_record("demonstrator=scripted", f"demonstrator.races={args.races}")
    started = time.perf_counter()
    collected = collect_demonstrations(
        cfg.simulator, cfg.demonstrator, cfg.segmentation, 0, out / "scripted", resume=False
    )
    record_s = time.perf_counter() - started
    stats = demo_statistics(collected.primitives, collected.demo)
    ticks = sum(len(r) for r in collected.demo.races)
    print(f"== 1. scripted demonstrator, {args.races} races x 2 laps of E-Track 5, seed 0")
    print(f"   command: macrolab-record demonstrator=scripted output={out / 'scripted'}")
    for line in stats.lines():
        print("   " + line)
    print(
        f"   discarded attempts (left the track, re-driven): {collected.demo.metadata.get('discarded_attempts')}"
    )
    print(
        f"   max |lateral offset|: {max(np.abs(r.lateral_m).max() for r in collected.demo.races):.2f} m (edge at 10 m)"
    )
    print(
        f"   macrolab-generate input={collected.primitives_path}: {generate(collected.primitives_path, out / 'generate_scripted')}"
    )

    # 2. telemetry ---------------------------------------------------------------------------
    telemetry_cfg = compose_record(
        "demonstrator=telemetry", "demonstrator.path=x", "segmentation=telemetry"
    )
    mapping = to_container(telemetry_cfg.demonstrator.mapping)
    first = DemoSet(collected.demo.races[:1], collected.demo.metadata)
    export = export_telemetry(first, out / "telemetry" / "sim_racing_60hz.csv", mapping)
    # an analogue wheel and pedals jitter: add sensor noise in the export's own units
    rng = np.random.default_rng(0)
    lines = export.read_text().splitlines()
    table = np.array([row.split(",") for row in lines[1:]], float)
    table[:, 1] += rng.normal(0, 1.5, len(table))  # wheel degrees
    table[:, 2:4] = np.clip(
        table[:, 2:4] + rng.normal(0, 0.8, (len(table), 2)) * (table[:, 2:4] > 0), 0, 100
    )
    np.savetxt(export, table, fmt="%.4f", delimiter=",", header=lines[0], comments="")
    imported = collect_demonstrations(
        telemetry_cfg.simulator,
        {**to_container(telemetry_cfg.demonstrator), "path": str(export)},
        telemetry_cfg.segmentation,
        0,
        out / "telemetry",
    )
    tstats = demo_statistics(imported.primitives, imported.demo)
    print(
        "\n== 2. race 0 as a 60 Hz sim-racing telemetry export (SteeringAngle deg, Throttle/Brake %, jitter), imported"
    )
    print(
        f"   command: macrolab-record demonstrator=telemetry demonstrator.path={export} segmentation=telemetry"
    )
    print(
        f"   {len(table)} samples at {imported.demo.metadata.get('source_rate_hz'):.1f} Hz -> {len(imported.demo.races[0])} ticks of 20 ms"
    )
    for line in tstats.lines()[2:]:
        print("   " + line)
    print(
        f"   macrolab-generate input={imported.primitives_path}: {generate(imported.primitives_path, out / 'generate_telemetry')}"
    )

    # 3. bad files ---------------------------------------------------------------------------
    print("\n== 3. bad demo files")
    text = gzip.decompress(collected.demo_path.read_bytes()).decode().splitlines()
    header = text[2].split(",")
    bad_dir = out / "bad"
    bad_dir.mkdir(parents=True, exist_ok=True)

    def with_field(row: int, column: str, value: str) -> list[str]:
        lines = list(text)
        fields = lines[row - 1].split(",")
        fields[header.index(column)] = value
        lines[row - 1] = ",".join(fields)
        return lines

    cases = {
        "truncated.csv": text[: len(text) // 3] + [text[len(text) // 3][:7]],
        "nan.csv": with_field(500, "steer", "nan"),
        "time_backwards.csv": with_field(800, "t_ms", "100"),
        "missing_column.csv": text[:2] + [text[2].replace(",brake", ",brk")] + text[3:],
        "tick_not_dt.csv": with_field(900, "t_ms", str(float(text[898].split(",")[1]) + 25)),
    }
    for name, lines in cases.items():
        path = bad_dir / name
        path.write_text("\n".join(lines) + "\n")
        try:
            load_demo(path)
            print(f"   {name}: NOT REFUSED")
        except DataFileError as error:
            print(f"   {name}: error: {error}")

    # 4. speed -------------------------------------------------------------------------------
    print("\n== 4. speed (one core)")
    env = registry.build("simulator", simulator_for_laps(to_container(cfg.simulator), 2))
    env.reset(seed=0)
    action = np.array([0.0, 0.3, 0.0], np.float32)
    n = 20000
    started = time.perf_counter()
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    bare = n / (time.perf_counter() - started)
    recorded = ticks / record_s
    print(f"   simulator env.step alone, constant action: {bare:,.0f} ticks/s")
    print(
        f"   scripted driver + recording + demo file + segmentation: {recorded:,.0f} ticks/s "
        f"({record_s:.1f} s for {ticks:,} ticks; {recorded / bare:.2f}x the bare simulator)"
    )
    all_ticks = [r.movements for r in collected.demo.races]
    started = time.perf_counter()
    for _ in range(5):
        segment_races(all_ticks, SegmentationOptions())
    seg = 5 * ticks / (time.perf_counter() - started)
    print(f"   segmentation: {seg:,.0f} ticks/s ({seg / bare:.0f}x the simulator's tick rate)")


if __name__ == "__main__":
    main()
