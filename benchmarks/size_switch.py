"""What a size switch costs: ``dvc exp run -S size=<s>`` for each size in turn, in a fresh clone.

    nice python benchmarks/size_switch.py                              # smoke, smoke_twin, smoke
    nice python benchmarks/size_switch.py --sizes default smoke default   # the default's round trip

The clone holds the repository's tracked files (``tests/smoke_clone.py``); ``smoke_twin`` is a
test-only size with smoke's settings under another name, added to the clone's params_sizes.yaml
alone, so its run is the cost of a new size and the switch back shows what a size run before costs.
Prints, per switch, its wall time and the stages DVC ran and skipped, then the disk use of the
sizes' folders and the DVC cache (hardlinks counted once, as ``du`` does). ``--keep DIR`` leaves the
clone there.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from smoke_clone import add_test_size, smoke_clone, smoke_env  # noqa: E402

TWIN = "smoke_twin"


def du_mb(repo: Path, paths: list[str]) -> float:
    """Megabytes under ``paths`` together, each hardlinked file counted once."""
    there = [p for p in paths if (repo / p).exists()]
    if not there:
        return 0.0
    out = subprocess.run(["du", "-sck", *there], cwd=repo, capture_output=True, text=True, check=True).stdout
    return float(out.strip().splitlines()[-1].split()[0]) / 1024


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", nargs="+", default=["smoke", TWIN, "smoke"])
    ap.add_argument("--keep", type=Path, help="make the clone here (an empty or new folder) and keep it")
    args = ap.parse_args()
    tmp = None if args.keep else tempfile.TemporaryDirectory(prefix="size_switch_")
    repo = args.keep or Path(tmp.name) / "repo"
    repo.mkdir(parents=True, exist_ok=True)
    smoke_clone(repo)
    if TWIN in args.sizes:
        add_test_size(repo, TWIN)
    rows = []
    for size in args.sizes:
        t0 = time.perf_counter()
        p = subprocess.run(["dvc", "exp", "run", "-S", f"size={size}"], cwd=repo, env=smoke_env(repo),
                           capture_output=True, text=True)
        sec = time.perf_counter() - t0
        log = p.stdout + p.stderr
        if p.returncode:
            print(log[-3000:], file=sys.stderr)
            print(f"dvc exp run -S size={size} failed", file=sys.stderr)
            return 1
        ran = re.findall(r"Running stage '([^']+)'", log)
        skipped = re.findall(r"Stage '([^']+)' didn't change, skipping", log)
        cached = re.findall(r"Stage '([^']+)' is cached", log)
        rows.append((size, sec, len(ran), len(skipped), len(cached)))
    print(f"{'dvc exp run -S size=':<22} {'wall s':>8} {'ran':>4} {'skipped':>8} {'run cache':>10}")
    for size, sec, ran, skipped, cached in rows:
        print(f"{size:<22} {sec:>8.1f} {ran:>4} {skipped:>8} {cached:>10}")
    sizes = sorted(set(args.sizes))
    folders = [f"{d}/{s}" for d in ("raw", "processed", "models", "rollouts", "deploy_runs") for s in sizes]
    print("disk (MB, hardlinks once):")
    for s in sizes:
        own = [f for f in folders if f.endswith(f"/{s}")]
        print(f"  {s}: workspace outputs {du_mb(repo, own):.1f}, reports {du_mb(repo, [f'reports/{s}']):.1f}")
    print(f"  all sizes' workspace outputs + .dvc/cache: {du_mb(repo, folders + ['.dvc/cache']):.1f} "
          f"(.dvc/cache alone {du_mb(repo, ['.dvc/cache']):.1f})")
    if tmp:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
