"""The scenario file reference, generated from the schema declarations."""

from harness.encounters import Encounter
from harness.scenario import ENVELOPE_KEYS, Scenario
from harness.schema import reference_rows


def scenario_reference() -> str:
    lines = ["| key | default | allowed | meaning |", "|---|---|---|---|"]
    for key, default, allowed, doc in reference_rows(Scenario):
        doc = doc.replace("|", "\\|")  # a literal bar would end the Markdown cell
        lines.append(f"| `{key}` | {default} | {allowed} | {doc} |")
        if key.startswith("agents[].") and key.removeprefix("agents[].") == ENVELOPE_KEYS[-1]:
            keys = ", ".join(f"`{k}`" for k in ENVELOPE_KEYS)
            lines.append(f"| `agent_defaults.*` | | {keys} | the same envelope keys, once for all agents; an agent's own value wins |")
            for e_key, e_default, e_allowed, e_doc in reference_rows(Encounter, "encounter."):
                lines.append(f"| `{e_key}` | {e_default} | {e_allowed} | {e_doc.replace('|', chr(92) + '|')} |")
    return "\n".join(lines)
