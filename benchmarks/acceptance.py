"""The command line both controller acceptance benchmarks share: run the named runs (or a
subset), print a line per run and a PASS/MISS line per target, write the JSON."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable

from machine import machine_info, pin_to_one_core, write_results


def acceptance_main(name: str, doc: str, runs: list, run: Callable, line: Callable[[str, dict], str],
                    check: Callable[[dict], list], extra: Callable[[dict], dict] | None = None,
                    targets_on_subset: bool = True) -> int:
    """`runs`: tuples whose first item is the run's name and which `run(*spec)` takes; `line`
    formats one run's result; `check` gives the target rows; `extra` more payload keys. With
    `targets_on_subset` False, a run of `--only` a subset writes no targets."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / f"{name}.json"))
    parser.add_argument("--only", default=None, help="comma-separated run names")
    args = parser.parse_args()
    pin_to_one_core()
    results = {}
    for spec in runs:
        if args.only and spec[0] not in args.only.split(","):
            continue
        results[spec[0]] = run(*spec)
        print(line(spec[0], results[spec[0]]), flush=True)
    payload = {"benchmark": name, "machine": machine_info(), "one_core": True, "runs": results}
    if targets_on_subset or not args.only:
        payload["targets"] = check(results)
        for row in payload["targets"]:
            print(f"  [{'PASS' if row['pass'] else 'MISS'}] {row['target']}: {row['key']} = {row['measured']}")
    payload.update(extra(results) if extra is not None else {})
    write_results(args.out, payload)
    return 0
