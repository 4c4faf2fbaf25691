"""Running a campaign: every run once, each stored as it finishes, resumable.

Each finished run is stored at once as ``OUT/<sweep>/runs/<index>.json``
(written whole or not at all); a rerun of the same campaign skips every run
whose stored key (:meth:`Campaign.run_key`: its spec, and the profiles it
flies) is unchanged, so an interrupted campaign resumes. A stored
file that is unreadable or of the wrong shape counts as not finished.
When aircraft fly, the linear figures of the campaign's gain sets come first
(:mod:`harness.campaigns.linear`, stored and resumed the same way) and every
row carries its design point's.
"""

from pathlib import Path

from harness.campaigns import linear
from harness.campaigns.keys import stored_run
from harness.campaigns.stats import flown_column
from harness.campaigns.sweep import Campaign, RunSpec
from harness.config.laws import DEFAULT_LAW
from harness.config.overrides import split_override
from harness.config.scaling import Scaling, physical_value
from harness.output.files import clear_partials, write_json_atomic
from harness.results.records import from_json


def run_campaign(campaign: Campaign, out_dir: Path, executor, progress=None, linear_progress=None, with_linear: bool = True) -> tuple[list[dict], int]:
    """Every run of the campaign, resuming from what ``out_dir`` holds; returns (rows by index, runs done now).
    ``with_linear``: also the linear figures of its gain sets, where aircraft fly."""
    figures = linear.linear_figures(campaign, out_dir, executor, linear_progress) if with_linear and linear.applies(campaign) else None
    runs_dir = out_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    clear_partials(runs_dir)  # writes an interrupt cut short: their runs are redone
    rows: dict[int, dict] = {}
    todo = []
    for spec in campaign.runs():
        doc = stored_run(runs_dir / f"{spec.index:06d}.json", campaign.run_key(spec))
        if doc is not None:
            rows[spec.index] = doc
        else:
            todo.append(spec)
    total = campaign.n_runs
    failed = sum(r["status"] != "completed" for r in rows.values())
    if progress:
        progress(len(rows), total, failed)
    tasks = ((spec, (str(campaign.base), campaign.mode, spec.overrides, False, campaign.aircraft_path)) for spec in todo)
    for spec, result in executor.run(tasks):
        doc = _row(campaign, spec, result)
        write_json_atomic(runs_dir / f"{spec.index:06d}.json", doc)
        rows[spec.index] = doc
        failed += doc["status"] != "completed"
        if progress:
            progress(len(rows), total, failed)
    ordered = [rows[k] for k in sorted(rows)]
    if figures is not None:
        ordered = [r | figures.columns[r["point"]] for r in ordered]
    return ordered, len(todo)


def _row(campaign: Campaign, spec: RunSpec, result: dict) -> dict:
    doc = {"index": spec.index, "point": spec.point, "replicate": spec.replicate, "seed": campaign.seed + spec.replicate}
    doc |= {k: v for k, v in spec.values}
    scaling = result.pop("scaling", None)
    if scaling is not None and scaling["units"] == "paper":
        # where the aircraft flew the key in other units, the value as flown beside it
        flown = from_json(Scaling, scaling)
        kind = _law_kind(campaign, spec)
        doc |= {flown_column(k): physical_value(k, v, flown, kind) for k, v in spec.values}
    doc |= result
    doc["command"] = campaign.command(spec)
    doc["key"] = campaign.run_key(spec)
    return doc


def _law_kind(campaign: Campaign, spec: RunSpec) -> str:
    """The law a run flew (its own keys scale as it declares them): the last override of
    ``law.kind``, else the base file's."""
    kinds = [split_override(o)[1] for o in spec.overrides if o.partition("=")[0].strip() == "law.kind"]
    base = campaign.base_table.get("law", {})
    return str(kinds[-1]) if kinds else str(base.get("kind", DEFAULT_LAW) if isinstance(base, dict) else DEFAULT_LAW)
