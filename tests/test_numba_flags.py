"""No fast-math code in a compiled function that does not ask for it, whatever ran first (``_numba_cache``)."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

# In a fresh numba cache, run the package's fastmath kernels first (a small HJI solve of the 7-D and the 8-D
# low-speed game, the batch relative dynamics, two replans), then list every compiled function of the package
# that was compiled without fastmath but holds fast-math instructions.
SCRIPT = textwrap.dedent("""
    import importlib, pkgutil, sys, tempfile, warnings
    import numpy as np
    warnings.simplefilter("ignore")
    import weaving_cosim
    from numba.core.registry import CPUDispatcher
    from weaving_cosim.planning import InteractionPlanner, PlannerSettings
    from weaving_cosim.reachability.build import build_value_function, slew_grid, vehicle_grid
    from weaving_cosim.reachability.relative_dynamics import relative_dynamics
    from weaving_cosim.reachability.slew_game import SlewGame
    from weaving_cosim.reachability.solver import SolverSettings
    from weaving_cosim.road import WeavingRoad
    from weaving_cosim.vehicles.low_speed import LowSpeedSettings

    short = SolverSettings(horizon=0.1, tol=None)
    with tempfile.TemporaryDirectory() as d:
        build_value_function(vehicle_grid((5, 5, 3, 3, 3, 3, 3)), settings=short, cache_dir=d, progress=False)
        build_value_function(slew_grid((5, 5, 3, 3, 3, 3, 3, 3), standstill=True),
                             SlewGame(steer_terms=True, low_speed=LowSpeedSettings()), settings=short, cache_dir=d,
                             progress=False)
    relative_dynamics(np.tile([1.0, 2.0, 0.1, 8.0, 0.1, 7.0, 0.05], (4, 1)), np.tile([0.01, 100.0], (4, 1)),
                      np.tile([0.1, 0.5], (4, 1)))
    planner = InteractionPlanner(PlannerSettings(goal_lane=2), designated=["human"])
    road = WeavingRoad((0.0, 3.7, 7.4), 3.7, 0.0, 1e6)
    for k in range(2):
        cars = [[8.0 * 0.3 * k + 2.0, 7.4, 0.0, 8.0], [8.0 * 0.3 * k - 12.0, 3.7, 0.0, 9.0]]
        planner.plan(0.3 * k, [8.0 * 0.3 * k, 3.7, 0.0, 8.0, 0.0, 0.0], cars, road, ["human", "car0"])
    for info in pkgutil.walk_packages(weaving_cosim.__path__, "weaving_cosim."):
        importlib.import_module(info.name)
    seen = set()
    for name, mod in list(sys.modules.items()):
        if not name.startswith("weaving_cosim"):
            continue
        for attr, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == name and id(obj) not in seen:
                seen.add(id(obj))
                if not obj.targetoptions.get("fastmath"):
                    for sig, ir in obj.inspect_llvm().items():
                        if " fast " in ir:
                            print(f"{name}.{attr} {sig}")
    print("checked", len(seen))
""")


def test_no_fastmath_kernel_leaves_fast_code_in_a_shared_function(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "NUMBA_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=600,
                         cwd=Path(__file__).resolve().parent.parent)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stdout.strip().splitlines()
    assert lines and lines[-1].startswith("checked "), out.stdout
    assert int(lines[-1].split()[1]) > 50  # the package's compiled functions were found
    assert lines[:-1] == [], "compiled with a fastmath caller's flags:\n" + "\n".join(lines[:-1])
