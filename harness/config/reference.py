"""The file references (scenario, sweep, aircraft profile, the laws), generated from the schema declarations."""

from dataclasses import fields

from harness.config.encounters import Encounter
from harness.config.laws import GROUP, installed_laws, resolve_law
from harness.config.profiles import Profile
from harness.config.scenario import ENVELOPE_KEYS, Law, Scenario
from harness.config.schema import reference_rows
from harness.config.sweepfile import DistributionDesign, RandomDesign, SweepFile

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
        if key == "law.kind":
            allowed = "an installed law's name, or `package.module:function`"
        if key == "law.*":  # the chosen law's own keys: the default law's, in full
            own = Law().params
            keys = ", ".join(f"`law.{f.name}`" for f in fields(own))
            lines.append(f"| `law.*` | | the chosen law's own keys | | {_esc(doc)}; `{Law().kind}` and `navigation_only` take {keys} |")
            lines.extend(_row(*row) for row in reference_rows(type(own), "law."))
            continue
        lines.append(_row(key, default, allowed, scale, doc))
        if k == last_agent_key:
            keys = ", ".join(f"`{k}`" for k in ENVELOPE_KEYS)
            lines.append(f"| `agent_defaults.*` | | {keys} | | the same envelope keys, once for all agents; an agent's own value wins |")
            for row in reference_rows(Encounter, "encounter."):
                lines.append(_row(*row))
    return "\n".join(lines)


def sweep_reference() -> str:
    lines = ["| key | default | allowed | meaning |", "|---|---|---|---|"]
    rows = [r for r in reference_rows(SweepFile) if not r[0].startswith(("random.", "distribution."))] + list(reference_rows(RandomDesign, "random."))
    rows += list(reference_rows(DistributionDesign, "distribution."))
    for key, default, allowed, _, doc in rows:
        lines.append(f"| `{key}` | {_esc(default)} | {_esc(allowed)} | {_esc(doc)} |")
    return "\n".join(lines)


def profile_reference() -> str:
    lines = ["| key | default | allowed | meaning |", "|---|---|---|---|"]
    for key, default, allowed, _, doc in reference_rows(Profile):
        lines.append(f"| `{key}` | {_esc(default)} | {_esc(allowed)} | {_esc(doc)} |")
    return "\n".join(lines)


def law_reference(kind: str) -> str:
    """One law: what it does (its docstring's summary), where it comes from, and its own keys."""
    law = resolve_law(kind)
    lines = [f"law `{kind}`: {law.summary}" if law.summary else f"law `{kind}`", "", f"source: {law.source}"]
    if law.declaration.stateful:
        lines.append("keeps its own state between law steps")
    shared = ", ".join(f"`law.{f.name}`" for f in fields(Law) if f.name != "params")
    lines += ["", f"Besides {shared} (every law's), `[law]` takes:", ""]
    rows = list(reference_rows(law.params, "law."))
    if not rows:
        return "\n".join(lines[:-3] + ["", f"It takes no keys of its own besides {shared} (every law's)."])
    lines += HEADER + [_row(*row) for row in rows]
    return "\n".join(lines)


def laws_reference() -> str:
    """The installed laws, with where each comes from."""
    lines = ["| law | source | what it does |", "|---|---|---|"]
    for name, law in installed_laws().items():
        try:
            summary = resolve_law(name).summary
        except LookupError as exc:  # registered, but it does not load: say why
            summary = f"(does not load: {exc})"
        lines.append(f"| `{name}` | entry point of {_esc(law.distribution)}: `{law.target}` | {_esc(summary)} |")
    lines += ["", f"Installed: entry points of the group `{GROUP}`. Any other law: `law.kind = \"package.module:function\"`."]
    return "\n".join(lines)


def law_command(kind: str) -> int:
    """``harness reference --law [NAME]``: one law's reference, or the installed laws."""
    from harness.config.laws import LawNotFound
    from harness.config.schema import ABSENT, ConfigError, Problem

    try:
        print(law_reference(kind) if kind else laws_reference())
    except LawNotFound as exc:
        what = f"--law {kind}: not a law: expected" if kind else "the installed laws:"
        raise ConfigError("harness reference", [Problem("", ABSENT, f"{what} {exc.expected}")]) from None
    return 0
