"""quadsym's campaign against crazyflow's batched simulator, side by side (prints figures).

    python3 tests/benchmarks/bench_crazyflow.py [--flights 1024] [--duration 20] [--repeat 3]
                                                [--crazyflow-python PATH] [--devices 2]

The same count and length of flights on this machine, interleaved, medians of ``--repeat``:

- **quadsym**: ``quadsym campaign -n FLIGHTS/2 --knob mass=0.1,attitude=30 --duration D
  --workers 2 --quiet`` as a user runs it (a fresh process, the compiled-code cache warm):
  FLIGHTS flights (FT and PD on each draw) of the paper's controller, RK4 in float64 at 1 kHz,
  random draws, per-sample metrics, the outputs and figures written;
- **crazyflow**: FLIGHTS identical worlds of its default Crazyflie (first-principles dynamics,
  Euler, float32, 1 kHz physics) under its own state controller (100 Hz) holding a set-point,
  split over ``--devices`` XLA CPU devices; its *warm run* (after JIT compilation) and its
  whole process (import, compilation and run).

crazyflow is a benchmark extra, never a test or run-time dependency: it is looked for in this
interpreter, or in the one ``--crazyflow-python`` names (a separate virtual environment:
``python3 -m venv /tmp/cf && /tmp/cf/bin/pip install crazyflow``; its numpy, JAX and MuJoCo
need not agree with quadsym's).  Without it, only quadsym's figure is printed.
"""
import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadsym.defaults import STUDY_DURATION_S

#: The peer's run, in its own interpreter: N worlds, duration s, physics rate Hz, devices.
PEER = r'''
import json, os, sys, time
n, duration, rate, devices = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
if devices > 1:
    os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
t0 = time.perf_counter()
import numpy as np
import jax
from crazyflow.sim import Sim
sim = Sim(n_worlds=n, n_drones=1, control="state", freq=rate, device="cpu")
if devices > 1:
    from crazyflow.sim.sharding import world_mesh
    sim.shard(world_mesh(jax.devices()))
cmd = np.zeros((n, 1, 16), dtype=np.float32)
cmd[:, 0, 2] = 1.0                          # hold 1 m
per = sim.freq // sim.control_freq

def fly(seconds):
    sim.reset()
    for _ in range(int(round(seconds * sim.control_freq))):
        sim.state_control(cmd)
        sim.step(per)
    sim.data.states.pos.block_until_ready()

t1 = time.perf_counter()
fly(0.1)                                    # JIT compilation
t2 = time.perf_counter()
fly(duration)
t3 = time.perf_counter()
import crazyflow
print(json.dumps(dict(compile_s=t2 - t1, run_s=t3 - t2, process_s=t3 - t0,
                      version=getattr(crazyflow, "__version__", "?"), devices=len(jax.devices()),
                      control_hz=sim.control_freq, physics_hz=sim.freq)))
'''


def has_crazyflow(python):
    """Whether ``python`` imports crazyflow."""
    try:
        return subprocess.run([python, "-c", "import crazyflow"], capture_output=True,
                              timeout=300).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def run_quadsym(draws, duration, workers):
    """Wall time (s) of the campaign command, as a user runs it."""
    out = Path(tempfile.mkdtemp(prefix="quadsym-bench-")) / "camp"
    try:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "quadsym.cli", "campaign", "-n", str(draws), "--knob",
                        "mass=0.1,attitude=30", "--duration", f"{duration:g}", "--workers",
                        str(workers), "--quiet", "--out-dir", str(out)], check=True,
                       capture_output=True, timeout=1800,
                       cwd=Path(__file__).resolve().parents[2])   # this tree's quadsym (python -m)
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(out.parent, ignore_errors=True)


def run_peer(python, flights, duration, devices):
    """The peer's figures (dict: compile_s, run_s, process_s, version, ...)."""
    with tempfile.TemporaryDirectory(prefix="crazyflow-bench-") as cwd:   # MuJoCo's log lands there
        res = subprocess.run([python, "-c", PEER, str(flights), f"{duration:g}", "1000", str(devices)],
                             capture_output=True, text=True, timeout=1800, cwd=cwd)
    if res.returncode != 0:
        raise RuntimeError("crazyflow run failed: " + res.stderr.strip().splitlines()[-1])
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None):
    """Run the side-by-side benchmark and print its table.

    Parameters
    ----------
    argv : list of str, optional
        ``--flights``, ``--duration`` (s), ``--repeat``, ``--crazyflow-python``,
        ``--devices``, ``--workers`` (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code 0.
    """
    ap = argparse.ArgumentParser(prog="bench_crazyflow.py", description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=1024, help="flights (quadsym: FT and PD on flights/2 draws)")
    ap.add_argument("--duration", type=float, default=STUDY_DURATION_S, help="flight length, s")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved runs of each (medians)")
    ap.add_argument("--crazyflow-python", default=None, help="interpreter with crazyflow installed")
    ap.add_argument("--devices", type=int, default=2, help="XLA CPU devices of the peer")
    ap.add_argument("--workers", type=int, default=2, help="quadsym's local workers")
    a = ap.parse_args(argv)
    python = a.crazyflow_python or sys.executable
    peer = has_crazyflow(python)
    if not peer:
        print(f"crazyflow is not importable by {python}: install it in a separate environment "
              "(python3 -m venv /tmp/cf && /tmp/cf/bin/pip install crazyflow) and pass "
              "--crazyflow-python /tmp/cf/bin/python; quadsym only below")
    draws = a.flights // 2
    run_quadsym(1, a.duration, a.workers)           # fill the compiled-code cache
    ours, theirs = [], []
    for _ in range(a.repeat):
        ours.append(run_quadsym(draws, a.duration, a.workers))
        if peer:
            theirs.append(run_peer(python, a.flights, a.duration, a.devices))
    q = statistics.median(ours)
    print(f"{2 * draws} flights of {a.duration:g} s at 1 kHz, medians of {a.repeat} interleaved runs:")
    print("| simulator | what is timed | s | quadsym ahead by |")
    print("|---|---|---:|---:|")
    print(f"| quadsym | `quadsym campaign` end to end ({a.workers} workers, figures written) | {q:.2f} | |")
    if peer:
        run = statistics.median(t["run_s"] for t in theirs)
        proc = statistics.median(t["process_s"] for t in theirs)
        comp = statistics.median(t["compile_s"] for t in theirs)
        v, d = theirs[0]["version"], theirs[0]["devices"]
        print(f"| crazyflow {v} | warm run ({d} CPU devices, JIT compilation of {comp:.1f} s excluded) "
              f"| {run:.2f} | {run / q:.2f}x |")
        print(f"| crazyflow {v} | whole process (import, compilation, run) | {proc:.2f} | {proc / q:.2f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
