"""The ``robot:`` spec field: a named preset or explicit planar-arm parameters."""

from __future__ import annotations

import copy
import functools
from importlib import resources

import numpy as np
import yaml

from runtime.robots import PlanarArm
from synth.spec import REQUIRED, Section

PRESETS = ("uarm",)


def preset_parameters(name: str) -> dict:
    """The packaged parameters of a preset robot (``synth/data/<name>.yaml``, sources inside);
    a fresh copy each call, since callers fill in their overrides."""
    return copy.deepcopy(_packaged(name))


@functools.lru_cache(maxsize=None)
def _packaged(name: str) -> dict:
    text = resources.files("synth").joinpath("data", f"{name}.yaml").read_text("utf-8")
    return yaml.safe_load(text)


def read_robot(parent: Section, key: str = "robot") -> PlanarArm:
    """``robot: uarm``, or a mapping with ``preset`` and/or ``links`` plus optional
    ``viscous_friction`` (N m s/rad), ``gravity`` (m/s²) and ``payload`` (kg).

    With a ``preset``, ``links`` overrides the preset's links field by field: one entry per
    preset link, each giving only the fields that differ (``links: [{mass: 1.2}, {}, {}]``).
    """
    value = parent.raw(key)
    if isinstance(value, str):
        parent.string(key, choices=PRESETS)
        return PlanarArm.from_dict(preset_parameters(value))
    section = parent.section(key)
    params = preset_parameters(section.string("preset", choices=PRESETS)) if section.has("preset") else {}
    if section.has("links") or not params:
        preset_links = params.get("links")
        count = _link_count(section, None if preset_links is None else len(preset_links))
        params["links"] = [_read_link(section, i, {} if preset_links is None else preset_links[i])
                           for i in range(count)]
    n = len(params["links"])
    friction = section.vector("viscous_friction", n, params.get("viscous_friction", 0.0),
                              min=0.0, unit="N m s/rad")
    params["viscous_friction"] = np.asarray(friction, dtype=float).tolist()   # scalar default or (n,)
    params["gravity"] = section.number("gravity", params.get("gravity", 0.0), unit="m/s^2")
    params["payload"] = section.number("payload", params.get("payload", 0.0), min=0.0, unit="kg")
    section.finish()
    try:
        return PlanarArm.from_dict(params)
    except ValueError as exc:
        raise section.error(str(exc)) from None


def _link_count(section: Section, preset_count: int | None) -> int:
    """The number of links listed; with a preset, exactly the preset's number."""
    links = section.raw("links")
    expected = "a list of {mass, length, com, inertia}"
    if not isinstance(links, list) or not links:
        raise section.error("expected a non-empty list of links", "links", expected)
    if preset_count is not None and len(links) != preset_count:
        raise section.error(f"the preset has {preset_count} links, the list {len(links)}", "links",
                            f"one entry per preset link, each with the fields to override ({{}} for none)")
    return len(links)


def _read_link(section: Section, i: int, preset: dict) -> dict:
    """Link ``i``: each field from the spec, else from the ``preset`` link (required without one)."""
    link = Section(section.spec, section.path + ("links", i), section.raw("links")[i])
    out = {"mass": link.number("mass", preset.get("mass", REQUIRED), min=0.0, strict_min=True, unit="kg"),
           "length": link.number("length", preset.get("length", REQUIRED), min=0.0, strict_min=True, unit="m"),
           "com": link.number("com", preset.get("com", REQUIRED), min=0.0, unit="m"),
           "inertia": link.number("inertia", preset.get("inertia", REQUIRED), min=0.0, strict_min=True,
                                  unit="kg m^2")}
    link.finish()
    return out
