"""Baseline verdicts as JUnit XML, the test report every CI system reads.

One ``<testsuite>`` per check, one ``<testcase>`` per scenario and mode: ``classname`` is
``<folder>.<scenario>`` and ``name`` the mode, so a CI groups a scenario's worlds together
under its suite (Jenkins reads the part before the last dot as the package; dots within a
folder or scenario name become ``_`` so that it splits there, and ``file`` keeps the real
path). ``time`` is the run's wall time. A failed check is a ``<failure>`` whose ``message``
is the verdict and whose text is the diff row with the command that flies the case; a run
the harness could not fly at all is an ``<error>``. A passing case's diff row is its
``<system-out>``, so it shows its margin too.

XML 1.0 cannot hold most control characters, even escaped: they (and the C1 controls a
terminal acts on) are written as Python escapes (``\\x1b``), as :mod:`harness.output.text`
prints them.
"""

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from harness.output.files import replace_atomically

_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\ud800-\udfff\ufffe\uffff]")


def xml_safe(text: str) -> str:
    """``text`` with every character XML 1.0 cannot hold (and the C1 controls) as a Python escape."""
    return _NOT_XML.sub(lambda m: repr(m.group())[1:-1], str(text))


@dataclass(frozen=True)
class JunitCase:
    classname: str
    name: str
    time_s: float
    file: str
    failure: str | None = None  # the verdict's one line; None when the case passed
    detail: str = ""  # the failure's text
    error: bool = False  # the case could not be run (as against a check that failed)
    output: str = ""


def junit_xml(suite_name: str, cases: list[JunitCase]) -> str:
    failures = sum(c.failure is not None and not c.error for c in cases)
    errors = sum(c.failure is not None and c.error for c in cases)
    counts = {"tests": str(len(cases)), "failures": str(failures), "errors": str(errors)}
    total = f"{sum(c.time_s for c in cases):.3f}"
    root = ET.Element("testsuites", name=xml_safe(suite_name), **counts, time=total)
    suite = ET.SubElement(root, "testsuite", name=xml_safe(suite_name), **counts, skipped="0", time=total)
    for c in cases:
        case = ET.SubElement(suite, "testcase", classname=xml_safe(c.classname), name=xml_safe(c.name), time=f"{c.time_s:.3f}", file=xml_safe(c.file))
        if c.failure is not None:
            kind = "error" if c.error else "failure"
            element = ET.SubElement(case, kind, message=xml_safe(c.failure), type="run error" if c.error else "baseline check")
            element.text = xml_safe(c.detail)
        if c.output:
            ET.SubElement(case, "system-out").text = xml_safe(c.output)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _dotless(name: str) -> str:
    return name.replace(".", "_")


def verdict_cases(scenario_dir: Path, verdicts, baselines: dict, paths: dict, overrides=(), aircraft_path=()) -> list[JunitCase]:
    """One JUnit case per verdict; ``paths`` maps a scenario to its file."""
    from harness.campaigns.baseline import diff_table, failure_text

    folder = _dotless(Path(scenario_dir).resolve().name or "scenarios")
    return [
        JunitCase(
            classname=f"{folder}.{_dotless(v.scenario)}", name=v.mode, time_s=v.wall_s or 0.0, file=str(paths[v.scenario]),
            failure=None if v.ok else f"{v.scenario} {v.mode}: {v.problem}",
            detail="" if v.ok else failure_text(v, baselines, paths[v.scenario], overrides, aircraft_path),
            error=v.run_error, output=diff_table([v], baselines) if v.ok else "",
        )
        for v in verdicts
    ]


def write_verdicts(path: Path, scenario_dir: Path, verdicts, baselines: dict, paths: dict, overrides=(), aircraft_path=()) -> None:
    """The check's verdicts as a JUnit XML file, written whole or not at all."""
    cases = verdict_cases(scenario_dir, verdicts, baselines, paths, overrides, aircraft_path)
    data = junit_xml(f"harness baseline check {scenario_dir}", cases).encode("utf-8")  # as its declaration says, whatever the locale
    replace_atomically(Path(path), lambda tmp: tmp.write_bytes(data))
