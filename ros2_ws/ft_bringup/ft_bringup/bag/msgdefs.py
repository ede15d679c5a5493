"""Message definitions and type hashes from the installed ROS 2 interface packages.

``message_definition`` builds the ``ros2msg`` schema text exactly as rosbag2 (Jazzy) does: the root
``.msg`` text verbatim, then each dependency not yet included (depth first, dependencies of one file in
sorted order) preceded by a newline, a line of 80 ``=`` and a line ``MSG: pkg/Type`` (the name as it is
written in the referring file, package-qualified).
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from ft_msgs_py.message_types import message_class, split_type_name  # noqa: F401 (re-exported)

DELIMITER = '=' * 80 + '\n'
# Field types at the start of a line, as rosbag2's LocalMessageDefinitionSource matches them.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string',
})


def _share_roots() -> list[Path]:
    roots = [Path(p) / 'share' for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    roots.append(Path(sys.prefix) / 'share')
    return roots


@functools.cache
def share_dir(package: str) -> Path:
    """The share directory of an installed interface package (AMENT_PREFIX_PATH, then sys.prefix)."""
    for root in _share_roots():
        candidate = root / package
        if candidate.is_dir():
            return candidate
    raise ValueError(f'package {package!r}: no share directory under {[str(r) for r in _share_roots()]}')


def _interface_file(type_name: str, ext: str) -> Path:
    pkg, ns, name = split_type_name(type_name)
    path = share_dir(pkg) / ns / f'{name}.{ext}'
    if not path.is_file():
        raise ValueError(f'type {type_name!r}: definition file {path} not found')
    return path


@functools.cache
def _msg_text(type_name: str) -> str:
    return _interface_file(type_name, 'msg').read_text(encoding='utf-8')


def _dependencies(text: str, package: str) -> list[str]:
    deps: set[str] = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


@functools.cache
def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` (rosbag2's schema data)."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f'type {type_name!r}: message definition nesting too deep')
        text = _msg_text(name)
        out = text
        for dep in _dependencies(text, split_type_name(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + DELIMITER + f'MSG: {dep}\n' + append(dep, depth - 1)
        return out

    return append(type_name, 50)


@functools.cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash from the installed ``<Type>.json`` type description."""
    pkg, ns, name = split_type_name(type_name)
    full = f'{pkg}/{ns}/{name}'
    data = json.loads(_interface_file(type_name, 'json').read_text(encoding='utf-8'))
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full:
            return str(entry['hash_string'])
    raise ValueError(f'type {type_name!r}: no hash for {full} in its type description file')


