"""Golden runs: fixed-seed closed-loop runs whose every dataset must not change in a refactor.

A case is a shipped plan × a scenario × a controller, run through the CLI exactly as a
user would (``mmtrack plan`` once per plan, then ``mmtrack simulate``), so the harness
does not depend on the library's internal layout. Every dataset of the run file
(``reference/``, ``plan/``, ``run/``; the timing datasets excepted) and the summary (its
timing keys and the plan path excepted) is fingerprinted: a SHA-256 of its bytes, plus float sums for a
comparison to a tolerance on a platform other than the recording one (another BLAS kernel
rounds differently; on the recording platform the comparison is bit for bit).

    python -m tests.golden record      # writes tests/data/golden.json (after a deliberate change)
    python -m tests.golden compare     # every case against it; non-zero exit on a difference
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from importlib.metadata import version
from pathlib import Path
from typing import Any

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "golden.json"
PLANS = ("straight_pass.yaml", "straight_pass.csv", "curved_pass.yaml", "pick_and_place.yaml")
SCENARIOS = ("nominal", "part_offset", "payload", "noise_delay", "obstacle_path")
CONTROLLERS = ("ltv_mpc", "ltv_mpc_precise", "classical")
SEED = 7
# obstacle positions of obstacle_path are laid out for the plans driving along y = 0
SCENARIO_PLANS = {"obstacle_path": ("straight_pass.yaml", "pick_and_place.yaml")}
TIMING_DATASETS = ("run/controller_time", "run/solve_time")
TIMING_SUMMARY_KEYS = ("wall_s", "real_time_factor", "over_budget")  # and every "*_ms"
PATH_SUMMARY_KEYS = ("source",)  # the plan's path as given: differs between checkouts
RELATIVE_TOLERANCE = 1e-6  # off the recording platform


def cases() -> list[tuple[str, str, str]]:
    """Every (plan, scenario, controller) of the golden grid."""
    return [
        (plan, scenario, controller)
        for plan in PLANS
        for scenario in SCENARIOS
        if plan in SCENARIO_PLANS.get(scenario, PLANS)
        for controller in CONTROLLERS
    ]


def case_key(plan: str, scenario: str, controller: str) -> str:
    return f"{plan}|{scenario}|{controller}"


def platform_tag() -> str:
    """What decides the rounding: CPU kernel of the BLAS and the numerical packages' versions."""
    from threadpoolctl import threadpool_info

    blas = sorted(
        f"{i.get('internal_api')}:{i.get('architecture')}"
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    )
    packages = [f"{p}={version(p)}" for p in ("numpy", "scipy", "pin", "casadi", "daqp", "toppra")]
    return ";".join([*blas, *packages])


def _mmtrack(*args: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "mmtrack", *args], capture_output=True, text=True, check=False
    )
    if result.returncode != 0:
        raise RuntimeError(f"mmtrack {' '.join(args)} failed: {result.stderr[-2000:]}")


def fingerprint(array: np.ndarray) -> dict[str, Any]:
    """SHA-256 of the bytes, the shape and (numeric arrays) the sum and the sum of magnitudes."""
    out: dict[str, Any] = {"shape": list(array.shape), "dtype": array.dtype.str}
    if array.dtype.kind == "O":
        out["sha256"] = hashlib.sha256("\x00".join(map(str, array.ravel())).encode()).hexdigest()
        return out
    out["sha256"] = hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()
    values = array.astype(np.float64)
    out["sum"], out["abs_sum"] = float(values.sum()), float(np.abs(values).sum())
    return out


def run_fingerprints(path: Path) -> dict[str, dict[str, Any]]:
    """Fingerprint of every dataset in the run file and of its summary."""
    out: dict[str, dict[str, Any]] = {}
    with h5py.File(path, "r") as f:

        def visit(name: str, obj: object) -> None:
            if isinstance(obj, h5py.Dataset) and name not in TIMING_DATASETS:
                value = obj[()]
                if isinstance(value, bytes):  # a text dataset (robot/urdf): its bytes
                    value = np.frombuffer(value, dtype=np.uint8)
                out[name] = fingerprint(value)

        f.visititems(visit)
        summary = json.loads(f["summary"].attrs["json"])
    text = json.dumps(_without_timing(summary), sort_keys=True)
    out["summary"] = {"sha256": hashlib.sha256(text.encode()).hexdigest()}
    return out


def _without_timing(value: Any) -> Any:
    """``value`` without the wall-clock entries (``*_ms``, ``wall_s``, ``real_time_factor``) and
    the plan's path (``source``: as given, so it differs between checkouts)."""
    if isinstance(value, dict):
        return {
            k: _without_timing(v)
            for k, v in value.items()
            if not (k.endswith("_ms") or k in TIMING_SUMMARY_KEYS or k in PATH_SUMMARY_KEYS)
        }
    if isinstance(value, list):  # the events (a replan's compute is wall-clock time)
        return [_without_timing(v) for v in value]
    return value


def run_case(plan: str, scenario: str, controller: str, reference: Path, folder: Path) -> dict:
    out = folder / f"{plan}.{scenario}.{controller}.h5"
    args = ["simulate", str(reference), "-o", str(out), "--force", "-q"]
    args += ["--controller", controller, "--seed", str(SEED)]
    if scenario != "nominal":
        args += ["--scenario", scenario]
    _mmtrack(*args)
    return run_fingerprints(out)


def record_all(folder: Path, selection: list[tuple[str, str, str]], jobs: int = 2) -> dict:
    """Fingerprints of every case in ``selection``, run in ``folder``."""
    references = {}
    for plan in sorted({c[0] for c in selection}):
        references[plan] = folder / f"{plan}.reference.h5"
        _mmtrack("plan", str(ROOT / "trajectories" / plan), "-o", str(references[plan]), "-q")
    with ProcessPoolExecutor(jobs) as pool:
        futures = {
            case_key(*c): pool.submit(run_case, *c, references[c[0]], folder) for c in selection
        }
        return {key: future.result() for key, future in futures.items()}


def differences(golden: dict, key: str, now: dict[str, dict[str, Any]]) -> list[str]:
    """What differs between the golden fingerprints of case ``key`` and ``now``."""
    same_platform = golden["platform"] == platform_tag()
    expected = golden["cases"][key]
    problems = []
    for name in sorted(set(expected) | set(now)):
        a, b = expected.get(name), now.get(name)
        if a is None or b is None:
            problems.append(f"{name}: {'new' if a is None else 'missing'}")
        elif same_platform and a["sha256"] != b["sha256"]:
            problems.append(f"{name}: bytes differ (sum {a.get('sum')} -> {b.get('sum')})")
        elif not same_platform and "sum" in a:
            if a["shape"] != b["shape"]:
                problems.append(f"{name}: shape {a['shape']} -> {b['shape']}")
            for stat in ("sum", "abs_sum"):
                scale = max(abs(a["abs_sum"]), 1e-300)
                if abs(a[stat] - b[stat]) > RELATIVE_TOLERANCE * scale:
                    problems.append(f"{name}: {stat} {a[stat]!r} -> {b[stat]!r}")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("record", "compare"))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        results = record_all(Path(tmp), cases(), args.jobs)
    if args.action == "record":
        GOLDEN.parent.mkdir(exist_ok=True)
        payload = {"platform": platform_tag(), "seed": SEED, "cases": results}
        GOLDEN.write_text(json.dumps(payload, indent=1, sort_keys=True) + "\n")
        print(f"recorded {len(results)} cases in {GOLDEN}")
        return 0
    golden = json.loads(GOLDEN.read_text())
    failed = 0
    for key, now in results.items():
        problems = differences(golden, key, now)
        failed += bool(problems)
        print(f"{'DIFF' if problems else 'same'}  {key}")
        for line in problems:
            print(f"      {line}")
    print(f"{len(results) - failed}/{len(results)} cases identical")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
