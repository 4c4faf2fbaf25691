"""Laws by name: an installed law (an entry point of the group below) or ``package.module:function``.

Every law, the harness's own included, is found the same way: a package
registers ``NAME = "package.module:function"`` in its ``pyproject.toml`` under
``[project.entry-points."deconfliction_harness.laws"]``, or a scenario names
the function itself. The function carries its declaration
(:func:`controllers.lawkit.law`): its parameters, and its state if it keeps one.
"""

import functools
import importlib
import importlib.metadata
import re
from dataclasses import dataclass
from typing import Callable

from controllers.lawkit import LawDeclaration, declaration_of, summary_of

GROUP = "deconfliction_harness.laws"
DEFAULT_LAW = "roelofsen2015"
_MODULE_FUNCTION = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class InstalledLaw:
    name: str
    target: str  # "package.module:function"
    distribution: str  # "name version" of the package that registers it


@dataclass(frozen=True, eq=False)
class ResolvedLaw:
    """A law ready to fly: its function and declaration, and where it was found."""

    kind: str  # as the scenario names it
    function: Callable
    declaration: LawDeclaration
    source: str  # "entry point of NAME VERSION: module:function", or "module:function"

    @property
    def params(self) -> type:
        return self.declaration.params

    @property
    def summary(self) -> str:
        return summary_of(self.function)


class LawNotFound(LookupError):
    """``expected`` says what the kind should have been, for a Problem."""

    def __init__(self, expected: str):
        self.expected = expected
        super().__init__(expected)


@functools.cache
def installed_laws() -> dict[str, InstalledLaw]:
    """Every law registered in the group, by name; a name two packages register differently is an error."""
    found: dict[str, InstalledLaw] = {}
    for ep in importlib.metadata.entry_points(group=GROUP):
        dist = f"{ep.dist.name} {ep.dist.version}" if ep.dist is not None else "an unnamed distribution"
        law = InstalledLaw(ep.name, ep.value, dist)
        other = found.get(ep.name)
        if other is not None and other.target != law.target:
            raise LawNotFound(
                f"one law per name, but {ep.name!r} is registered by {other.distribution} ({other.target}) "
                f"and by {dist} ({law.target}): uninstall one"
            )
        found.setdefault(ep.name, law)
    return dict(sorted(found.items()))


def installed_text() -> str:
    names = ", ".join(f'"{n}"' for n in installed_laws())
    return f"installed laws: {names}" if names else "no laws are installed (install the harness, `pip install -e .`, to register its own)"


def _expected() -> str:
    return f"an installed law or package.module:function ({installed_text()})"


@functools.cache
def resolve_law(kind: str) -> ResolvedLaw:
    """The law ``kind`` names; raise LawNotFound saying why not and what is installed."""
    laws = installed_laws()
    if kind in laws:
        law = laws[kind]
        source = f"entry point of {law.distribution}: {law.target}"
        target = law.target
    elif _MODULE_FUNCTION.fullmatch(kind):
        source = target = kind
    else:
        import difflib

        close = difflib.get_close_matches(kind, list(laws), n=1)
        hint = f' (did you mean "{close[0]}"?)' if close else ""
        raise LawNotFound(_expected() + hint)
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise LawNotFound(f"{_expected()}; {target}: no module named {exc.name!r}") from None
    except Exception as exc:  # a plugin whose import fails: say so, without its traceback
        raise LawNotFound(f"{_expected()}; importing {module_name} failed: {type(exc).__name__}: {exc}") from None
    function = getattr(module, attr, None)
    if function is None:
        raise LawNotFound(f"{_expected()}; {module_name} has no {attr!r}")
    declaration = declaration_of(function)
    if declaration is None:
        raise LawNotFound(f"{_expected()}; {target} is not a law: decorate it with controllers.lawkit.law(PARAMS)")
    return ResolvedLaw(kind, function, declaration, source)
