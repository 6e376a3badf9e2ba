"""YAML recipes: what one run is, checked strictly before it starts.

A recipe names the robot (URDF, compliant base, task), the initial state, the
reference path, the gains, the resolver, the simulation settings and the
outputs.  Every key is checked: an unknown key, a wrong type, a missing file,
a joint or frame that does not exist or an unknown resolver raises a
:class:`~trep_pin.exceptions.RecipeError` whose message starts with
``<file>: <key>:`` and says what was expected.  The full schema, with units,
is in ``README.md`` ("Recipes").
"""

from .build import build_experiment, build_path, build_robot
from .document import Recipe, load_recipe, parse_recipe
from .metrics_section import metric_names
from .robot_section import mount_of
from .schema import SCHEMA, schema_entry
from .sweep_section import SWEEP_MODES, summary_metrics
from .yaml_loader import load_yaml

__all__ = [
    "SCHEMA",
    "SWEEP_MODES",
    "Recipe",
    "build_experiment",
    "build_path",
    "build_robot",
    "load_recipe",
    "load_yaml",
    "metric_names",
    "mount_of",
    "parse_recipe",
    "schema_entry",
    "summary_metrics",
]
