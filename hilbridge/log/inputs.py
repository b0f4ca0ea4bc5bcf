"""The profiles a log ran with, stored in it, and read back from it.

Every log hilbridge writes stores the profile files it ran with (vehicle, environment, bridge,
mission, trajectory, scenario, timing spec) as MCAP attachments, once, at the start: name
``<kind>:<original path>``, media type ``application/toml``, data the exact bytes the profile
was read from (:func:`hilbridge.profiles.loader.read_profile` keeps them as ``raw``). ``replay
--mode resim``, ``compare`` and ``identify`` load the profiles from there by default
(:func:`profile_of_log`), so that a log is enough on any machine; ``--vehicle`` (and the
others) still override, and a log written before (no attachments) falls back to the path its
``run`` metadata names. A playback's log carries the played log's profiles
(:func:`carry_profiles`); a sweep's kept run log stores its base profiles with the run's values
set (:func:`hilbridge.sweep.run.attach_run_profiles`).

Attachments are MCAP's own records for files (the MCAP specification, "Attachment"); Foxglove
lists them in its attachments panel.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final, Protocol

from hilbridge.errors import ProfileError
from hilbridge.log.reader import open_log

__all__ = [
    "KINDS",
    "MEDIA_TYPE",
    "StoredProfile",
    "attach_profiles",
    "attachment_name",
    "carry_profiles",
    "profile_of_log",
    "stored_profiles",
]

MEDIA_TYPE: Final = "application/toml"

#: kind → (module, loader function); every loader takes ``(name_or_path, *, data=None)``
_LOADERS: Final[dict[str, tuple[str, str]]] = {
    "vehicle": ("hilbridge.profiles.vehicle", "load_vehicle_profile"),
    "environment": ("hilbridge.profiles.environment", "load_environment_profile"),
    "bridge": ("hilbridge.profiles.bridge", "load_bridge_profile"),
    "mission": ("hilbridge.profiles.mission", "load_mission_profile"),
    "trajectory": ("hilbridge.planning.profile", "load_trajectory_profile"),
    "scenario": ("hilbridge.scenarios.profile", "load_scenario"),
    "timing": ("hilbridge.timing.spec", "load_timing_spec"),
}
KINDS: Final = tuple(_LOADERS)


class _Attaches(Protocol):
    def attach(self, name: str, data: bytes, *, media_type: str = ...) -> None: ...


def attachment_name(kind: str, path: str) -> str:
    """``vehicle:/home/me/my_auv.toml``: the kind, then the path the profile was read from."""
    if kind not in _LOADERS:
        raise ValueError(f"unknown profile kind {kind!r}; one of {', '.join(KINDS)}")
    return f"{kind}:{path}"


def _source(profile: Any) -> str:
    return str(getattr(profile, "source", "") or getattr(profile, "path", ""))


def attach_profiles(recorder: _Attaches, profiles: Mapping[str, Any]) -> None:
    """Store each loaded profile (kind → profile, or None) in ``recorder``'s log. A profile
    built in memory (no bytes read) has nothing to store and is skipped."""
    for kind, profile in profiles.items():
        raw = getattr(profile, "raw", b"") if profile is not None else b""
        if raw:
            recorder.attach(attachment_name(kind, _source(profile)), raw, media_type=MEDIA_TYPE)


@dataclass(frozen=True)
class StoredProfile:
    """One profile as a log stores it."""

    kind: str
    #: the path it was read from when the log was written
    path: str
    data: bytes
    #: the log it is stored in
    log: str

    def load(self) -> Any:
        """The profile, parsed from the stored bytes; its ``source`` is the original path. A
        profile this version cannot read any more is a ProfileError naming the log."""
        module, func = _LOADERS[self.kind]
        loader = getattr(importlib.import_module(module), func)
        try:
            return loader(self.path, data=self.data)
        except ProfileError as exc:
            where = f"{exc.path} (as stored in {self.log})"
            raise ProfileError(where, exc.key, exc.problem) from None


def stored_profiles(log: str | os.PathLike[str]) -> dict[str, StoredProfile]:
    """kind → the profile the log stores (the first of a kind); empty for a log written
    before profiles were stored."""
    out: dict[str, StoredProfile] = {}
    for a in open_log(log).attachments():
        kind, sep, path = a.name.partition(":")
        if sep and kind in _LOADERS and a.media_type == MEDIA_TYPE and kind not in out:
            out[kind] = StoredProfile(kind, path, bytes(a.data), os.fspath(log))
    return out


def carry_profiles(recorder: _Attaches, log: str | os.PathLike[str]) -> dict[str, StoredProfile]:
    """Store in ``recorder``'s log the profiles ``log`` stores, as it stores them (original
    path, exact bytes): a log made from another (``replay --mode playback``) ran with that
    log's profiles. Returns them."""
    stored = stored_profiles(log)
    for s in stored.values():
        recorder.attach(attachment_name(s.kind, s.path), s.data, media_type=MEDIA_TYPE)
    return stored


def profile_of_log(
    log: str | os.PathLike[str],
    kind: str,
    override: str | os.PathLike[str] | None = None,
    default: str | None = None,
    *,
    stored: Mapping[str, StoredProfile] | None = None,
) -> Any:
    """The ``kind`` profile to analyse ``log`` with: ``override`` (a shipped name or a path)
    if given, else the one the log stores, else the path its ``run`` metadata names (a log
    written before profiles were stored), else ``default``; None if none of them is.
    ``stored``: the log's :func:`stored_profiles`, when the caller has read them already."""
    module, func = _LOADERS[kind]
    loader = getattr(importlib.import_module(module), func)
    if override:
        return loader(override)
    found = (stored_profiles(log) if stored is None else stored).get(kind)
    if found is not None:
        return found.load()
    named = open_log(log).metadata().get("run", {}).get(kind) or default
    return loader(named) if named else None
