"""A robot as content, not a path: the robot TOML and every catalogue it pulls in (a URDF robot: the URDF, its
sidecar and every collision mesh), each with its SHA-256.

A run, a trajectory file and a deploy all name a robot by its spec (a preset name, or the absolute path of a
robot TOML). What that spec means can change under them: the file is edited, its extra catalogue is edited,
or a relative path is resolved from another folder. ``robot_identity`` records what the spec meant when the
run or file was made; ``check_robot_identity`` refuses, naming the file that changed, when it means something
else now.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from modgait.core.errors import UserError
from modgait.robot.config import PRESETS, load_robot_config
from modgait.robot.urdf_import import urdf_files, urdf_robot_name

PACKAGE_PREFIX = "modgait:"  # files shipped with modgait are named "modgait:robot/catalogue.toml"


def resolve_robot_spec(spec: str) -> str:
    """A robot TOML or URDF path made absolute (so that it names the same file from any folder); anything else as
    it is."""
    if spec in PRESETS or not (spec.lower().endswith((".toml", ".urdf")) or Path(spec).is_file()):
        return spec
    return str(Path(spec).expanduser().resolve())


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _package_file(rel: str) -> tuple[str, bytes]:
    return PACKAGE_PREFIX + f"robot/{rel}", resources.files("modgait.robot").joinpath(rel).read_bytes()


def _read(path: Path, role: str) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise UserError(f"robot: cannot read the {role} '{path}' ({exc.strerror}); fix: restore it or "
                        "start from a robot that exists") from None


def robot_identity(spec: str, package_path: Sequence[str] = ()) -> dict[str, Any]:
    """What ``spec`` means now: {"spec", "name", "files": [{"role", "path", "sha256"}, ...], "sha256"}.

    Files in load order; role is "robot TOML" (the file, or the preset's), "module catalogue" (the built-in one,
    always merged under) or "extra catalogue" (the robot's own ``catalogue = ...``); for a URDF robot "robot
    URDF", "URDF sidecar" (when there is one) and "collision mesh" (each, found through `package_path` as the
    loader finds it). The top-level sha256 covers every file.
    """
    files: list[tuple[str, str, bytes]] = []
    if spec.lower().endswith(".urdf"):
        urdf = Path(resolve_robot_spec(spec))
        for role, path in urdf_files(urdf, package_path):
            files.append((role, str(path), _read(path, role)))
        name = urdf_robot_name(urdf)
        listed = [{"role": role, "path": p, "sha256": _sha256(data)} for role, p, data in files]
        combined = _sha256("\n".join(f"{f['role']}={f['sha256']}" for f in listed).encode())
        return {"spec": resolve_robot_spec(spec), "name": name, "files": listed, "sha256": combined}
    if spec in PRESETS:
        files.append(("robot TOML", *_package_file(f"presets/{spec}.toml")))
    else:
        path = Path(resolve_robot_spec(spec))
        files.append(("robot TOML", str(path), _read(path, "robot TOML")))
    files.append(("module catalogue", *_package_file("catalogue.toml")))
    cfg, path_or_none = load_robot_config(spec)
    if cfg.catalogue is not None:
        base = path_or_none.parent if path_or_none is not None else Path.cwd()
        extra = (base / cfg.catalogue).resolve()
        files.append(("extra catalogue", str(extra), _read(extra, "extra catalogue")))
    listed = [{"role": role, "path": p, "sha256": _sha256(data)} for role, p, data in files]
    combined = _sha256("\n".join(f"{f['role']}={f['sha256']}" for f in listed).encode())
    return {"spec": resolve_robot_spec(spec), "name": cfg.name, "files": listed, "sha256": combined}


def check_robot_identity(spec: str, stored: Mapping[str, Any], where: str, package_path: Sequence[str] = ()) -> None:
    """UserError unless ``spec`` still means the robot ``stored`` (a robot_identity) recorded in ``where``.

    The message names the first file whose content changed (or that appeared / went missing) and both hashes.
    """
    try:
        now = robot_identity(spec, package_path)
    except UserError as exc:
        raise UserError(f"{where}: its robot '{spec}' cannot be loaded any more ({exc}); fix: restore the robot "
                        "files it was made with") from None
    if now["sha256"] == stored.get("sha256"):
        return
    old_files = {(f.get("role"), f.get("path")): f.get("sha256") for f in stored.get("files", [])}
    new_files = {(f["role"], f["path"]): f["sha256"] for f in now["files"]}
    for key in [*old_files, *new_files]:
        role, path = key
        before, after = old_files.get(key), new_files.get(key)
        if before != after:
            what = ("is new" if before is None else "is no longer used" if after is None
                    else f"changed (sha256 {str(before)[:12]}... then, {str(after)[:12]}... now)")
            raise UserError(f"{where}: the {role} '{path}' {what}; the robot is not the one it was made with; "
                            "fix: restore that file, or start a new run / export a new trajectory")
    raise UserError(f"{where}: robot '{spec}' changed (sha256 {str(stored.get('sha256'))[:12]}... then, "
                    f"{now['sha256'][:12]}... now); fix: restore the robot files, or start a new run")


def legacy_toml_hash_matches(spec: str, sha256: str) -> bool:
    """Whether the robot TOML at ``spec`` still has ``sha256`` (the check runs of older modgait versions stored)."""
    try:
        return _sha256(Path(spec).read_bytes()) == sha256
    except OSError:
        return False
