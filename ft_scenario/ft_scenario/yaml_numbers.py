"""YAML loading with YAML 1.2 numbers: ``1e9``, ``1e-9``, ``-2.5E+3`` and ``.5`` are floats.

PyYAML implements YAML 1.1, whose float pattern needs a dot (``1.0e9``), so ``1e9`` loads as the
string '1e9'. ``NumberLoader`` is ``yaml.SafeLoader`` with the float pattern of YAML 1.2's core
schema (plus 1.1's ``_`` separators); everything else is unchanged.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

_FLOAT_TAG = "tag:yaml.org,2002:float"
_FLOAT = re.compile(r"""^(?:
    [-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
  | [-+]?(?:[0-9][0-9_]*)[eE][-+]?[0-9]+
  | [-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
  | [-+]?\.(?:inf|Inf|INF)
  | \.(?:nan|NaN|NAN)
)$""", re.X)


class NumberLoader(yaml.SafeLoader):
    """SafeLoader whose floats follow YAML 1.2 (see the module docstring)."""


NumberLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != _FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
NumberLoader.add_implicit_resolver(_FLOAT_TAG, _FLOAT, list("-+0123456789."))


def load(text: str) -> Any:
    """``yaml.safe_load`` with YAML 1.2 floats."""
    return yaml.load(text, Loader=NumberLoader)  # noqa: S506 -- a SafeLoader subclass
