"""Which model ``harness aircraft new MODEL`` scans: on the aircraft search path, else bundled with JSBSim.

The search is :mod:`harness.config.search`'s, without a scenario's folder (there is
none): the ``--aircraft-path`` directories, ``HARNESS_AIRCRAFT_PATH``, the package's
``aircraft/``, each holding ``D/models/aircraft/MODEL/MODEL.xml``; last, the models
bundled with the jsbsim package. The profile written names the model as it was found:
``[model] source = "path"`` or ``"bundled"``, so that a run resolves it the same way.
"""

from aircraft.jsbsim_fleet import JSBSimModel
from harness.config.schema import ConfigError, Problem
from harness.config.search import NotFound, bundled_model, find_model, search_path


def locate_model(name: str, aircraft_path, source: str) -> tuple[JSBSimModel, str, tuple]:
    """(the model, its ``[model] source``, the search directories) for model ``name``;
    ConfigError (named ``source``, key ``MODEL``) listing where it looked and what there is."""
    dirs = search_path(None, aircraft_path)
    try:
        return find_model(name, dirs), "path", dirs
    except NotFound as on_path:
        try:
            return bundled_model(name), "bundled", dirs
        except NotFound as bundled:
            raise ConfigError(source, [Problem("MODEL", name, f"{on_path.expected()}; or else {bundled.expected().removeprefix('a JSBSim model ')}")]) from None
