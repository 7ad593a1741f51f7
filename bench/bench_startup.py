"""Start-up cost of the ``prt`` command, side by side with ``python -c "import numpy"``.

    .venv/bin/python bench/bench_startup.py [--repeats 15]

A Makefile pipeline calls ``prt`` many times, so what a call costs before it does any work
matters. Each figure is the wall-clock time of a whole fresh process (interpreter start-up,
imports, the command, exit), measured in alternation with the others so that all see the
same machine load; medians of ``--repeats`` rounds. The reference is the same interpreter
importing numpy and nothing else: ``prt --version`` and ``prt --help`` need no numpy (target
≤ 0.6× the reference), ``prt info`` on a small lighting file reads it with numpy (target
≤ 1.5×).

The processes run with bytecode caching on, as an installed prt has it (an editable install's
modules are compiled on the first run and cached in ``__pycache__``): a shell that sets
``PYTHONDONTWRITEBYTECODE`` would otherwise make every run recompile prt's sources, which
pip-installed numpy never does, and the comparison would measure the compiler.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

TARGETS = {"prt --version": 0.6, "prt --help": 0.6, "prt info light.npz": 1.5}


def prt_executable() -> list[str]:
    """The installed ``prt`` beside this interpreter (the console script users run)."""
    exe = Path(sys.executable).with_name("prt")
    if exe.exists():
        return [str(exe)]
    return [sys.executable, "-m", "prt_cli.cli"]


#: The environment of the measured processes: bytecode caching on (module docstring).
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True,
                   env=ENV)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args(argv)

    import numpy as np

    from prt_cli.formats import save_lighting

    with tempfile.TemporaryDirectory() as tmp:
        light = os.path.join(tmp, "light.npz")
        save_lighting(light, np.eye(9, 3), {"source": "bench"})
        prt = prt_executable()
        cases = {
            "python -c pass": [sys.executable, "-c", "pass"],
            'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
            "prt --version": prt + ["--version"],
            "prt --help": prt + ["--help"],
            "prt info light.npz": prt + ["info", light],
        }
        for cmd in cases.values():          # warm the file cache and write the bytecode once
            wall(cmd)
        times = {name: [] for name in cases}
        for _ in range(args.repeats):
            for name, cmd in cases.items():
                times[name].append(wall(cmd))

    med = {name: statistics.median(t) for name, t in times.items()}
    ref = med['python -c "import numpy"']
    print(f"start-up of whole processes, medians of {args.repeats} interleaved rounds "
          f"({os.cpu_count()} cores; other load inflates every row alike)")
    for name, t in med.items():
        ratio = t / ref
        target = TARGETS.get(name)
        verdict = ""
        if target is not None:
            verdict = f"   target <= {target:g}x: {'meets' if ratio <= target else 'MISSES'}"
        print(f"  {name:<28} {t * 1e3:7.1f} ms   {ratio:5.2f}x numpy{verdict}")


if __name__ == "__main__":
    main()
