"""Campaigns: one sweep file, many runs, one table.

A sweep file (``scenarios/sweeps/*.toml``) names a base scenario (a file,
possibly an ``[encounter]``), a mode, fixed overrides, a design (a ``[grid]``
of values per key, or a seeded ``[random]`` design of ranges) and a number of
seeds per design point. Every run is the base scenario with ``--set``
overrides only, so any row reruns alone:
``harness run BASE --mode MODE --set KEY=VALUE ...`` (the ``command`` column).

Replicate k of every design point uses scenario seed ``seed + k``: common
random numbers, so differences between design points are not seed noise.

Each finished run is stored at once as ``OUT/<sweep>/runs/<index>.json``
(written whole or not at all); a rerun of the same campaign skips every run
whose stored spec is identical, so an interrupted campaign resumes. Runs
execute in local processes, or on a Dask cluster (``--scheduler``), with the
same function and the same results.
"""

import hashlib
import itertools
import json
import re
import shlex
import tomllib
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.files import write_json_atomic
from harness.run import run_scenario
from harness.scenario import NAME_PATTERN, load_scenario
from harness.schema import ABSENT, ConfigError, Problem, toml_literal
from harness.simulation import MODES

TOP_KEYS = ("name", "description", "base", "mode", "seed", "seeds", "set", "grid", "random")


def digest(data: bytes) -> str:
    """The short content hash that keys campaign files and runs."""
    return hashlib.sha256(data).hexdigest()[:16]


@dataclass(frozen=True)
class RunSpec:
    index: int
    point: int
    replicate: int
    values: tuple  # ((key, value), ...) of the design point
    overrides: tuple[str, ...]  # every --set of this run, seed included


@dataclass(frozen=True)
class Campaign:
    name: str
    description: str
    base: Path
    mode: str
    seed: int
    seeds: int
    fixed: tuple[str, ...]
    keys: tuple[str, ...]  # swept keys, in file order
    design: str  # "grid", "random" or "single"
    points: tuple[tuple, ...]  # per design point: the values, in ``keys`` order
    base_digest: str

    def runs(self) -> list[RunSpec]:
        out = []
        for p, values in enumerate(self.points):
            pairs = tuple(zip(self.keys, values))
            for r in range(self.seeds):
                sets = self.fixed + tuple(f"{k}={toml_literal(v)}" for k, v in pairs) + (f"seed={self.seed + r}",)
                out.append(RunSpec(len(out), p, r, pairs, sets))
        return out

    def run_key(self, spec: RunSpec) -> str:
        """What a stored run must match to be reused: the base file, the mode, the overrides."""
        return digest(json.dumps([self.base_digest, self.mode, list(spec.overrides)]).encode())

    def command(self, spec: RunSpec) -> str:
        sets = " ".join(f"--set {shlex.quote(s)}" for s in spec.overrides)
        return f"harness run {self.base} --mode {self.mode} {sets}"


def load_campaign(path) -> Campaign:
    path = Path(path)
    source = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(source, [Problem("", ABSENT, "no such file")]) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(source, [Problem("", ABSENT, f"not valid TOML: {exc}")]) from None
    problems: list[Problem] = []
    for key in raw:
        if key not in TOP_KEYS:
            problems.append(Problem(key, raw[key], f"; allowed keys: {', '.join(TOP_KEYS)}", unknown=True))

    def get(key, kind, default=ABSENT, check=None, expected=""):
        value = raw.get(key, default)
        if value is ABSENT:
            problems.append(Problem(key, ABSENT, expected))
            return None
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool or (check and not check(value)):
            problems.append(Problem(key, value, expected))
            return None
        return value

    name = get("name", str, check=lambda n: re.fullmatch(NAME_PATTERN, n) is not None, expected="a run name (letters, digits, _ . -)")
    description = get("description", str, "", expected="one line of text")
    base_text = get("base", str, expected="the base scenario file, relative to this sweep file")
    mode = get("mode", str, "unicycle", lambda m: m in MODES, f"one of {', '.join(MODES)}")
    seed = get("seed", int, 1, lambda s: s >= 0, "an integer >= 0")
    seeds = get("seeds", int, 1, lambda s: 1 <= s <= 100_000, "an integer in [1, 100000]: runs per design point")
    fixed = get("set", list, [], lambda v: all(isinstance(x, str) and "=" in x for x in v), 'a list of "KEY=VALUE" overrides for every run')
    base = None
    if base_text is not None:
        base = (path.parent / base_text).resolve()
        if not base.is_file():
            problems.append(Problem("base", base_text, f"an existing scenario file (looked for {base})"))
            base = None
    grid, rand = raw.get("grid"), raw.get("random")
    keys, points, design = (), ((),), "single"
    if grid is not None and rand is not None:
        problems.append(Problem("random", rand, "either [grid] or [random], not both"))
    elif grid is not None:
        if not isinstance(grid, dict) or not grid:
            problems.append(Problem("grid", grid, "a table of KEY = [values, ...]"))
        else:
            for k, v in grid.items():
                if not isinstance(v, list) or not v:
                    problems.append(Problem(f"grid.{k}", v, "a non-empty list of values"))
            keys, design = tuple(grid), "grid"
            points = tuple(itertools.product(*(grid[k] for k in keys))) if not problems else ((),)
    elif rand is not None:
        keys, points, design = _random_design(rand, seed if isinstance(seed, int) else 0, problems)
    if problems:
        raise ConfigError(source, problems)
    campaign = Campaign(name, description, base, mode, seed, seeds, tuple(fixed), keys, design, points, digest(base.read_bytes()))
    _check_design_points(campaign, source)
    return campaign


def _random_design(table, seed, problems):
    if not isinstance(table, dict):
        problems.append(Problem("random", table, "a table: samples = N and KEY = [low, high] ranges or [choices]"))
        return (), ((),), "random"
    samples = table.get("samples", ABSENT)
    if not isinstance(samples, int) or isinstance(samples, bool) or not 1 <= samples <= 100_000:
        problems.append(Problem("random.samples", samples, "an integer in [1, 100000]: design points to draw"))
        samples = 0
    keys = tuple(k for k in table if k != "samples")
    rng = np.random.default_rng([seed, 0x5EED])
    columns = []
    for k in keys:
        v = table[k]
        numeric = isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        if numeric and v[0] < v[1]:
            if all(isinstance(x, int) for x in v):
                columns.append([int(x) for x in rng.integers(v[0], v[1] + 1, samples)])
            else:
                columns.append([float(x) for x in rng.uniform(v[0], v[1], samples)])
        elif isinstance(v, list) and v and not numeric:
            columns.append([v[int(c)] for c in rng.integers(0, len(v), samples)])
        else:
            problems.append(Problem(f"random.{k}", v, "[low, high] with low < high (uniform), or a list of choices"))
    if problems or not keys:
        if not keys:
            problems.append(Problem("random", table, "at least one KEY = [low, high] to draw"))
        return keys, ((),), "random"
    return keys, tuple(zip(*columns)), "random"


def _check_design_points(campaign: Campaign, source: str):
    """Bad keys or values show now, before hours of runs: load every design point's scenario."""
    for spec in campaign.runs()[:: campaign.seeds]:  # runs go point by point, seeds within
        try:
            load_scenario(campaign.base, spec.overrides)
        except ConfigError as exc:
            raise ConfigError(source, [Problem(f"design point {spec.point} ({', '.join(f'{k}={v}' for k, v in spec.values)})", ABSENT, exc.render().replace("\n", "; "))]) from None


# -- one run ---------------------------------------------------------------

def headline_row(summary: dict) -> dict:
    """The metrics a campaign tabulates, from one run's summary."""
    agents = summary["agents"]
    row = {
        "status": summary["status"],
        "error": "" if summary["failure"] is None else f"{summary['failure']['agent']} at {summary['failure']['time_s']:.3f} s: {summary['failure']['cause']}",
        "min_margin_m": summary["min_margin_m"],
        "min_separation_m": summary["min_separation_m"],
        "intrusions": summary["intrusions"],
        "all_arrived": summary["all_arrived"],
        "arrived_fraction": sum(a["arrived"] for a in agents) / len(agents),
        "max_blocked_s": max(a["blocked_s"] for a in agents),
        # BlueSky's route efficiency: the straight route over the flown path, per agent
        "route_efficiency": float(np.mean([a["route_length_m"] / a["path_length_m"] if a["path_length_m"] > 0 else 1.0 for a in agents])),
        "max_turn_rate_rad_s": max(a["max_turn_rate_rad_s"] for a in agents),
    }
    if "bank_limited_fraction" in agents[0]:
        row["max_bank_limited_fraction"] = max(a["bank_limited_fraction"] for a in agents)
        row["max_altitude_deviation_m"] = max(a["altitude_deviation_max_m"] for a in agents)
    return row


def run_one(base: str, mode: str, overrides: tuple[str, ...]) -> dict:
    """Fly one run; never raises for a bad run: its row says what went wrong."""
    try:
        scenario = load_scenario(base, overrides)
        summary = run_scenario(scenario, mode, source=base, overrides=overrides)
        return headline_row(summary)
    except ConfigError as exc:
        return {"status": "error", "error": exc.render().replace("\n", "; ")}
    except Exception as exc:  # noqa: BLE001 - one broken run must not stop a campaign
        return {"status": "error", "error": f"{type(exc).__name__}: {exc}"}


# -- execution ---------------------------------------------------------------

class CampaignAborted(Exception):
    """The machinery under a campaign broke (a worker process died, the cluster went away)."""


class LocalExecutor:
    """``workers`` processes on this machine (1: in this process)."""

    def __init__(self, workers: int):
        self.workers = workers

    def run(self, tasks):
        """Yield ``(spec, row)`` as runs finish; ``tasks`` is a list of (spec, args)."""
        if self.workers == 1:
            for spec, args in tasks:
                yield spec, run_one(*args)
            return
        import concurrent.futures
        import multiprocessing
        from concurrent.futures.process import BrokenProcessPool

        context = multiprocessing.get_context("spawn")  # no JSBSim state crosses a fork
        with concurrent.futures.ProcessPoolExecutor(self.workers, mp_context=context) as pool:
            futures = {pool.submit(run_one, *args): spec for spec, args in tasks}
            try:
                for future in concurrent.futures.as_completed(futures):
                    try:
                        row = future.result()
                    except BrokenProcessPool as exc:
                        raise CampaignAborted(f"a worker process died ({exc})") from None
                    yield futures[future], row
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise


class DaskExecutor:
    """A Dask ``distributed`` cluster at ``address``: the same function on its workers."""

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--scheduler", [Problem("", address, 'the dask "distributed" package: pip install -e ".[cluster]"')]) from None
        try:
            self.client = Client(address, timeout="10s")
        except OSError as exc:
            raise ConfigError("--scheduler", [Problem("", address, f"a reachable Dask scheduler ({exc})")]) from None

    def run(self, tasks):
        from distributed import as_completed

        tag = uuid.uuid4().hex[:8]  # task keys unique to this campaign pass on a shared cluster
        futures = {self.client.submit(run_one, *args, pure=False, key=f"run-{spec.index}-{tag}"): spec for spec, args in tasks}
        try:
            for future in as_completed(futures):
                try:
                    row = future.result()
                except Exception as exc:  # noqa: BLE001 - run_one itself never raises: this is the cluster
                    raise CampaignAborted(f"the Dask cluster failed a run: {type(exc).__name__}: {exc}") from None
                yield futures[future], row
        finally:
            self.client.cancel(list(futures))
            self.client.close()


def run_campaign(campaign: Campaign, out_dir: Path, executor, progress=None) -> tuple[list[dict], int]:
    """Every run of the campaign, resuming from what ``out_dir`` holds; returns (rows by index, runs done now)."""
    runs_dir = out_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    for stale in runs_dir.glob("*.partial"):  # a write cut short by an interrupt: that run is redone
        stale.unlink()
    rows: dict[int, dict] = {}
    todo = []
    for spec in campaign.runs():
        key = campaign.run_key(spec)
        stored = runs_dir / f"{spec.index:06d}.json"
        if stored.exists():
            try:
                doc = json.loads(stored.read_text())
                if doc.get("key") == key:
                    rows[spec.index] = doc
                    continue
            except (json.JSONDecodeError, OSError):
                pass  # rerun it
        todo.append((spec, (str(campaign.base), campaign.mode, spec.overrides)))
    total = len(rows) + len(todo)
    if progress:
        progress(len(rows), total, 0)
    failed = sum(r["status"] != "completed" for r in rows.values())
    for spec, result in executor.run(todo):
        doc = _row(campaign, spec, result)
        write_json_atomic(runs_dir / f"{spec.index:06d}.json", doc)
        rows[spec.index] = doc
        failed += doc["status"] != "completed"
        if progress:
            progress(len(rows), total, failed)
    return [rows[k] for k in sorted(rows)], len(todo)


def _row(campaign: Campaign, spec: RunSpec, result: dict) -> dict:
    doc = {"index": spec.index, "point": spec.point, "replicate": spec.replicate, "seed": campaign.seed + spec.replicate}
    doc |= {k: v for k, v in spec.values}
    doc |= result
    doc["command"] = campaign.command(spec)
    doc["key"] = campaign.run_key(spec)
    return doc

