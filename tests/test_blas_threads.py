"""softsim's numerics on one BLAS thread, in a process whose BLAS has more (softsim used from
Python), and the caller's count back after each step."""

import json
import os
import subprocess
import sys
from pathlib import Path

from softsim.blas_threads import BLAS_THREAD_ENV

DESCRIPTION = Path(__file__).resolve().parents[1] / "descriptions" / "pneunet3.yaml"

# Run in a fresh process with no thread count in its environment, its BLAS set to two threads.
PRELUDE = """
import json, numpy, scipy.linalg
from threadpoolctl import threadpool_info, threadpool_limits
threadpool_limits(2)
def blas_threads():
    return sorted({library["num_threads"] for library in threadpool_info() if library["user_api"] == "blas"})
"""


def _run(script: str, **env: str) -> dict:
    clean = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_ENV}
    done = subprocess.run([sys.executable, "-c", PRELUDE + script], capture_output=True, text=True,
                          timeout=300, env={**clean, **env})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_scope_runs_blas_on_one_thread_and_gives_the_count_back():
    seen = _run("""
from softsim.blas_threads import blas_scope
scope = blas_scope()
before = blas_threads()
with scope():
    inside = blas_threads()
print(json.dumps({"before": before, "inside": inside, "after": blas_threads()}))
""")
    assert seen == {"before": [2], "inside": [1], "after": [2]}


def test_a_count_the_user_set_is_kept():
    seen = _run("""
from softsim.blas_threads import blas_scope
with blas_scope()():
    print(json.dumps({"inside": blas_threads()}))
""", OPENBLAS_NUM_THREADS="2")
    assert seen == {"inside": [2]}


def test_rk4_and_implicit_steps_run_on_one_thread_and_the_caller_keeps_two():
    seen = _run(f"""
from softsim.bench.rig import FingerRig, finger_model
from softsim.physics.solver import SolverSettings
model = finger_model({str(DESCRIPTION)!r})
seen = {{}}
for integrator, method in (("rk4", "_rk4_handover"), ("implicit", "_implicit_torque")):
    with FingerRig(model, SolverSettings(integrator=integrator)) as rig:
        work = getattr(rig.solver, method)
        def recorded(*args, work=work, integrator=integrator):
            seen[integrator] = blas_threads()
            return work(*args)
        setattr(rig.solver, method, recorded)
        rig.solver.step()
seen["after"] = blas_threads()
print(json.dumps(seen))
""")
    assert seen == {"rk4": [1], "implicit": [1], "after": [2]}
