"""The time of day (``light.time_of_day``, hours): the sun's path over a place on Earth, the moon
at night, and the colours of the sky, fog, light and background blended between the colour keys
of the day cycle (``[[day]]`` in a preset; vkclouds/config.py DEFAULT_DAY). Pure functions of
the config: ``daylit(cfg)`` is the config whose light, fog and background the hour gives, and
the Frame uniforms are built from it (vkclouds/scene/layouts.py)."""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np

from vkclouds.colour import linear_to_srgb, srgb_to_linear

HORIZON_FADE_DEG = 5.0  # the sun's (or moon's) light fades in over its first degrees above the horizon


def hour_of(cfg) -> float | None:
    """The hour the frame shows (time_of_day advanced by day_speed over render.time), or None
    when the time of day is off."""
    lt = cfg.light
    if lt.time_of_day < 0:
        return None
    return (lt.time_of_day + lt.day_speed * cfg.render.time) % 24.0


def sun_position(hour: float, latitude: float, declination: float, north: float) -> tuple[float, float]:
    """(elevation, azimuth) in degrees of the sun at local solar ``hour``: elevation from the
    hour angle, latitude and declination; azimuth in the scene's convention (from -z, positive
    right), the compass bearing (from north, through east) turned so north lies at ``north``."""
    h = math.radians(15.0 * (hour - 12.0))
    lat, dec = math.radians(latitude), math.radians(declination)
    sin_el = math.sin(lat) * math.sin(dec) + math.cos(lat) * math.cos(dec) * math.cos(h)
    elevation = math.degrees(math.asin(max(-1.0, min(1.0, sin_el))))
    bearing = math.degrees(math.atan2(math.sin(h), math.cos(h) * math.sin(lat) - math.tan(dec) * math.cos(lat))) + 180.0
    azimuth = (north + bearing + 180.0) % 360.0 - 180.0
    return elevation, azimuth


def light_body(hour: float, latitude: float, declination: float, north: float) -> tuple[float, float, float]:
    """(elevation, azimuth, strength) of what lights the scene: the sun while it is up, else the
    moon opposite it; the strength fades to 0 at the horizon, so the hand-over from sun to moon
    (both on the horizon then) is continuous."""
    el, az = sun_position(hour, latitude, declination, north)
    if el < 0.0:  # night: the moon, opposite the sun (a full moon)
        el, az = -el, (az + 360.0) % 360.0 - 180.0
    t = min(max(el / HORIZON_FADE_DEG, 0.0), 1.0)
    return el, az, t * t * (3.0 - 2.0 * t)


def key_at(keys, hour: float) -> dict:
    """The keys' values at ``hour``: the two keys around it (round the clock) blended linearly,
    colours in linear light (returned sRGB-encoded, like the config's colours)."""
    ordered = sorted(keys, key=lambda k: k.hour % 24.0)
    hours = [k.hour % 24.0 for k in ordered]
    h = hour % 24.0
    i = int(np.searchsorted(hours, h, side="right")) - 1  # the key at or before h (-1: before the first)
    a, b = ordered[i], ordered[(i + 1) % len(ordered)]
    ha, hb = hours[i] - (24.0 if i < 0 else 0.0), hours[(i + 1) % len(ordered)]
    if hb <= ha:
        hb += 24.0
    t = 0.0 if len(ordered) == 1 else (h - ha) / (hb - ha)
    out = {}
    for f in fields(a):
        if f.name == "hour":
            continue
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, tuple):
            lin = (1 - t) * srgb_to_linear(va) + t * srgb_to_linear(vb)
            out[f.name] = tuple(float(c) for c in linear_to_srgb(lin))
        else:
            out[f.name] = (1 - t) * va + t * vb
    return out


def daylit(cfg):
    """``cfg`` with its light, fog and background at the hour of the day (unchanged when
    light.time_of_day is off)."""
    hour = hour_of(cfg)
    if hour is None:
        return cfg
    lt = cfg.light
    el, az, strength = light_body(hour, lt.latitude, lt.declination, lt.north)
    k = key_at(cfg.day, hour)
    light = replace(
        lt,
        sun_elevation=el,
        sun_azimuth=az,
        sun_color=k["sun_color"],
        sun_intensity=k["sun_intensity"] * strength,
        sun_radiance=k["sun_radiance"],
        sky_zenith=k["sky_zenith"],
        sky_horizon=k["sky_horizon"],
        sky_ambient=k["sky_ambient"],
        bounce_ambient=k["bounce_ambient"],
        ambient=k["ambient"],
        albedo=k["albedo"],
    )
    return replace(cfg, light=light, fog=replace(cfg.fog, color=k["fog_color"]), background=replace(cfg.background, color=k["bg_color"]))
