"""Run the quick benchmarks and write their JSON under benchmarks/results/.

    python benchmarks/run_all.py

The long ones (training over seeds, physics evaluation of a run, 200-layout
primitive success) are separate scripts: see the README's Measurements.
"""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

JOBS = [
    ["bench_symbolic.py", "--out", str(RESULTS / "symbolic.json")],
    ["hidden_part_matters.py", "--out", str(RESULTS / "hidden_part.json")],
    ["bench_build.py"],
    ["bench_build_step_parts.py", "--out", str(RESULTS / "build_step_parts.json")],
]

if __name__ == "__main__":
    RESULTS.mkdir(exist_ok=True)
    for job in JOBS:
        print(f"== {job[0]}", flush=True)
        subprocess.run([sys.executable, str(HERE / job[0]), *job[1:]], check=True)
