"""ROS 2 message definitions: the full ``ros2msg`` schema text of a type, its RIHS01 hash, its Python class.

The ``.msg`` files are looked up (see :func:`message_definition_search_path`) in
``share/<pkg>/msg/`` of every prefix in ``AMENT_PREFIX_PATH``, under the running interpreter's
``sys.prefix`` and in the work tree's ``ros2_ws/src/<pkg>/msg/``. A service's request and
response are message types too (``pkg/srv/Name_Request``, ``pkg/srv/Name_Response``: the
twin's lockstep topics carry them): their definition is the part of ``srv/<Name>.srv`` before
or after its ``---`` line, looked up in the same places. Used by ttbi_io.bag (which re-exports
these names) and the dashboard's Foxglove bridge.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import sys
from pathlib import Path

#: Separator between the definitions of a ``ros2msg`` schema.
DEFINITION_SEPARATOR = "=" * 80

# rosbag2's (rosbag2_cpp LocalMessageDefinitionSource) rule for the dependencies of a .msg:
# the first word of a line, array suffix stripped, if it is not a primitive type.
_MSG_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string",
})
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_RE = re.compile(rf"^({_ROS_NAME})/(?:(msg)/)?({_ROS_NAME})$")
_SERVICE_PART_RE = re.compile(rf"^({_ROS_NAME})/srv/({_ROS_NAME})_(Request|Response)$")
_SERVICE_SEPARATOR_RE = re.compile(r"^---[ \t]*$", re.MULTILINE)
_MAX_DEPTH = 50


class MessageDefinitionNotFoundError(LookupError):
    """No .msg definition was found for a message type (or one of its dependencies)."""


class BagError(RuntimeError):
    """A bag cannot be written as asked (ttbi_io.bag), or a message definition cannot be
    resolved (its dependencies nested too deep)."""


# --------------------------------------------------------------------------------------------
# message definitions
# --------------------------------------------------------------------------------------------

def _split_type(msg_type: str) -> tuple[str, str]:
    """'pkg/msg/Name' or 'pkg/Name' -> ('pkg', 'Name'); 'pkg/srv/Name_Request' -> ('pkg', 'Name_Request')."""
    service = _SERVICE_PART_RE.match(msg_type.strip())
    if service:
        return service.group(1), f"{service.group(2)}_{service.group(3)}"
    match = _TYPE_RE.match(msg_type.strip())
    if not match:
        raise ValueError(
            f"not a ROS 2 message type name: {msg_type!r} (expected e.g. 'sensor_msgs/msg/Imu' or "
            "'pkg/srv/Name_Request')"
        )
    return match.group(1), match.group(3)


def normalize_type_name(msg_type: str) -> str:
    """'pkg/Name' or 'pkg/msg/Name' -> 'pkg/msg/Name'; 'pkg/srv/Name_Request' (or _Response) stays."""
    if _SERVICE_PART_RE.match(msg_type.strip()):
        return msg_type.strip()
    pkg, name = _split_type(msg_type)
    return f"{pkg}/msg/{name}"


def _service_part(msg_type: str) -> tuple[str, str, str] | None:
    """('pkg', 'Name', 'Request' or 'Response') of a service's request or response type, else None."""
    match = _SERVICE_PART_RE.match(msg_type.strip())
    return match.groups() if match else None


def _repo_src_dir() -> Path | None:
    """The ``ros2_ws/src`` folder above this file (its resolved path), if there is one."""
    for parent in Path(__file__).resolve().parents:
        if parent.name == "src" and parent.parent.name == "ros2_ws":
            return parent
    return None


def message_definition_search_path() -> list[Path]:
    """Directories searched for ``<pkg>/msg/<Name>.msg``, in order of precedence.

    Each entry is a directory holding one folder per package: ``<prefix>/share`` for the
    prefixes in AMENT_PREFIX_PATH, ``sys.prefix/share``, then the work tree's ``ros2_ws/src``.
    """
    dirs: list[Path] = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    dirs.append(Path(sys.prefix) / "share")
    src = _repo_src_dir()
    if src is not None:
        dirs.append(src)
    unique: list[Path] = []
    for d in dirs:
        if d not in unique:
            unique.append(d)
    return unique


_MSG_FILE_CACHE: dict[tuple[str, str, tuple[Path, ...]], Path] = {}


def _find_msg_file(pkg: str, name: str, search_path: tuple[Path, ...], folder: str = "msg",
                   suffix: str = ".msg") -> Path | None:
    key = (pkg, f"{folder}/{name}{suffix}", search_path)
    hit = _MSG_FILE_CACHE.get(key)
    if hit is not None:
        return hit
    for base in search_path:  # misses are not cached: a package may be built meanwhile
        candidate = base / pkg / folder / f"{name}{suffix}"
        if candidate.is_file():
            _MSG_FILE_CACHE[key] = candidate
            return candidate
    return None


def _msg_file(msg_type: str, root_type: str | None = None) -> Path:
    """The .msg file of a message type, or the .srv file of a service's request or response."""
    service = _service_part(msg_type)
    pkg, name = _split_type(msg_type)
    folder, file_name, suffix = ("srv", service[1], ".srv") if service else ("msg", name, ".msg")
    search_path = tuple(message_definition_search_path())
    path = _find_msg_file(pkg, file_name, search_path, folder, suffix)
    if path is None:
        where = "\n  ".join(str(d / pkg / folder) for d in search_path)
        needed = f" (needed by {root_type})" if root_type and root_type != msg_type else ""
        raise MessageDefinitionNotFoundError(
            f"no message definition for '{normalize_type_name(msg_type)}'{needed}: {file_name}{suffix} not found "
            f"in\n  {where}\n(is the package installed in the venv, or its prefix in AMENT_PREFIX_PATH?)"
        )
    return path


def _definition_text(msg_type: str, path: Path) -> str:
    """The .msg file's text, or the request or response part of a .srv file."""
    text = path.read_text(encoding="utf-8")
    service = _service_part(msg_type)
    if service is None:
        return text
    parts = _SERVICE_SEPARATOR_RE.split(text)
    if len(parts) != 2:
        raise MessageDefinitionNotFoundError(f"{path}: a service definition has one '---' line, found "
                                             f"{len(parts) - 1}")
    request, response = parts
    return request.rstrip("\n") + "\n" if service[2] == "Request" else response.lstrip("\n")


def _msg_dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for match in _MSG_FIELD_TYPE_RE.finditer(text):
        type_name = match.group(1)
        if type_name in _PRIMITIVE_TYPES:
            continue
        deps.add(type_name if "/" in type_name else f"{package}/{type_name}")
    return sorted(deps)


def find_message_definition(msg_type: str) -> str:
    """Full ``ros2msg`` schema text of a message type, with all its dependencies.

    ``msg_type`` is 'pkg/msg/Name' (or 'pkg/Name'). The text is what ``ros2 bag record`` stores:
    the type's .msg file as it is, then for each dependency not yet included (depth first, in
    sorted order) a newline, 80 '=', ``MSG: <dep as named in the .msg>`` and its .msg text.
    Raises MessageDefinitionNotFoundError naming the type that was not found.
    """
    root = normalize_type_name(msg_type)
    seen: set[str] = set()

    def append_recursive(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"reached max recursion depth resolving the definition of {root}")
        path = _msg_file(type_name, root)
        text = _definition_text(type_name, path)
        result = text
        for dep in _msg_dependencies(text, _split_type(type_name)[0]):
            key = normalize_type_name(dep)
            if key in seen:
                continue
            seen.add(key)
            result += "\n" + DEFINITION_SEPARATOR + "\nMSG: " + dep + "\n"
            result += append_recursive(dep, depth - 1)
        return result

    return append_recursive(root, _MAX_DEPTH)


def find_type_hash(msg_type: str, definition: str | None = None) -> str:
    """RIHS01 type hash of a message type, or '' if it cannot be had.

    Taken from the ``<Name>.json`` type description that rosidl installs next to the .msg; for a
    package that is only in the work tree, computed from the definition with ``rosbags``.
    """
    root = normalize_type_name(msg_type)
    try:
        msg_path = _msg_file(root)
    except MessageDefinitionNotFoundError:
        return ""
    json_path = msg_path.with_suffix(".json")
    if json_path.is_file():
        try:
            data = json.loads(json_path.read_text(encoding="utf-8"))
            for entry in data.get("type_hashes", []):
                if entry.get("type_name") == root:
                    return str(entry["hash_string"])
        except (ValueError, KeyError, TypeError):
            pass
    try:
        from rosbags.typesys import Stores, get_typestore, get_types_from_msg

        store = get_typestore(Stores.EMPTY)
        text = definition if definition is not None else find_message_definition(root)
        types = get_types_from_msg(text, root)
        if _service_part(root):       # rosbags names every type of a .msg text pkg/msg/Name or pkg/srv/msg/Name
            types = {root if key == root.replace("/srv/", "/srv/msg/") else key: value for key, value in types.items()}
        store.register(types)
        return store.hash_rihs01(root)
    except Exception:  # noqa: BLE001 - the hash is informative; a bag without one is valid
        return ""


class MessageTypeError(LookupError):
    """A message type has no Python class here (package not installed / not built)."""


def message_class(type_name: str):
    """The generated Python class of 'pkg/msg/Name' (or 'pkg/Name'), e.g. sensor_msgs.msg.Imu, or
    of a service's 'pkg/srv/Name_Request' / '_Response', e.g. ttbi_interfaces.srv.VehicleStep_Request.

    rosidl_runtime_py is not among the Jazzy wheels, so this imports ``pkg.msg`` (``pkg.srv``)
    by name, as rosidl_runtime_py.utilities.get_message does.
    """
    parts = type_name.split("/")
    service = _service_part(type_name)
    if service:
        pkg, kind, name = parts
    elif len(parts) == 2:
        (pkg, name), kind = parts, "msg"
    elif len(parts) == 3 and parts[1] == "msg":
        pkg, kind, name = parts
    else:
        raise MessageTypeError(f"not a message type name: {type_name!r}")
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
    except ImportError as exc:
        raise MessageTypeError(f"message type {type_name}: cannot import {pkg}.{kind} ({exc}); is the package "
                               "installed in the venv or built in ros2_ws (source scripts/env.sh)?") from None
    cls = getattr(module, name, None)
    if cls is None:
        raise MessageTypeError(f"message type {type_name}: {pkg}.{kind} has no {name}")
    return cls
