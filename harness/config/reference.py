"""The file references (scenario, sweep, aircraft profile), generated from the schema declarations."""

from harness.config.encounters import Encounter
from harness.config.profiles import Profile
from harness.config.scenario import ENVELOPE_KEYS, Scenario
from harness.config.schema import reference_rows
from harness.config.sweepfile import RandomDesign, SweepFile

HEADER = ["| key | default | allowed | 6-DOF paper units scale it as | meaning |", "|---|---|---|---|---|"]


def _esc(text: str) -> str:
    return text.replace("|", "\\|")  # a literal bar would end the Markdown cell


def _row(key, default, allowed, scale, doc) -> str:
    return f"| `{key}` | {_esc(default)} | {_esc(allowed)} | {scale} | {_esc(doc)} |"


def scenario_reference() -> str:
    rows = list(reference_rows(Scenario))
    last_agent_key = max(k for k, row in enumerate(rows) if row[0].startswith("agents[]."))
    lines = list(HEADER)
    for k, (key, default, allowed, scale, doc) in enumerate(rows):
        lines.append(_row(key, default, allowed, scale, doc))
        if k == last_agent_key:
            keys = ", ".join(f"`{k}`" for k in ENVELOPE_KEYS)
            lines.append(f"| `agent_defaults.*` | | {keys} | | the same envelope keys, once for all agents; an agent's own value wins |")
            for row in reference_rows(Encounter, "encounter."):
                lines.append(_row(*row))
    return "\n".join(lines)


def sweep_reference() -> str:
    lines = ["| key | default | allowed | meaning |", "|---|---|---|---|"]
    rows = [r for r in reference_rows(SweepFile) if not r[0].startswith("random.")] + list(reference_rows(RandomDesign, "random."))
    for key, default, allowed, _, doc in rows:
        lines.append(f"| `{key}` | {_esc(default)} | {_esc(allowed)} | {_esc(doc)} |")
    return "\n".join(lines)


def profile_reference() -> str:
    lines = ["| key | default | allowed | meaning |", "|---|---|---|---|"]
    for key, default, allowed, _, doc in reference_rows(Profile):
        lines.append(f"| `{key}` | {_esc(default)} | {_esc(allowed)} | {_esc(doc)} |")
    return "\n".join(lines)
