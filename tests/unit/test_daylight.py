"""The time of day (vkclouds/scene/daylight.py): the sun's direction per hour against an
independent solar model (rotating the sun's equatorial direction into the horizon frame), the
moon at night, colour keys that blend continuously round the clock (no step between frames of a
day cycle), presets that edit the keys, and rendered frames of a day."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from vkclouds.config import DEFAULT_DAY, Config, DayKey, resolve
from vkclouds.presets import load_preset
from vkclouds.scene.daylight import daylit, key_at, light_body, sun_position
from vkclouds.scene.layouts import sun_direction


def _sun_by_rotation(hour, lat, dec, north):
    """The sun's unit vector in the scene (x right, y up, -z ahead): its direction in equatorial
    coordinates (hour angle, declination), turned into east-north-up by the latitude, then
    placed with north at azimuth ``north`` (from -z, positive right)."""
    h, phi, d = math.radians(15 * (hour - 12)), math.radians(lat), math.radians(dec)
    # equatorial frame: x towards the meridian on the equator, y west (the hour angle grows
    # westward), z the celestial pole
    eq = np.array([math.cos(d) * math.cos(h), math.cos(d) * math.sin(h), math.sin(d)])
    # to (east, north, up): the pole is at altitude lat due north
    east = -eq[1]
    north_c = -math.sin(phi) * eq[0] + math.cos(phi) * eq[2]
    up = math.cos(phi) * eq[0] + math.sin(phi) * eq[2]
    # the scene: north at azimuth `north`, east a quarter turn to its right
    a = math.radians(north)
    n_vec = np.array([math.sin(a), 0.0, -math.cos(a)])
    e_vec = np.array([math.sin(a + math.pi / 2), 0.0, -math.cos(a + math.pi / 2)])
    return east * e_vec + north_c * n_vec + up * np.array([0.0, 1.0, 0.0])


@pytest.mark.parametrize("lat,dec,north", [(45.0, 0.0, 180.0), (60.0, 23.44, 180.0), (-33.9, -10.0, 30.0), (10.0, 20.0, -90.0)])
def test_the_sun_follows_its_path_hour_by_hour(lat, dec, north):
    for hour in np.arange(0.0, 24.0, 0.5):
        el, az = sun_position(hour, lat, dec, north)
        want = _sun_by_rotation(hour, lat, dec, north)
        assert np.allclose(sun_direction(el, az), want, atol=1e-9), (hour, el, az)


def test_equinox_at_45_degrees():
    """Sunrise due east at 6, noon due south 45 degrees up (straight ahead with north behind),
    sunset due west at 18, midnight 45 degrees below the northern horizon."""
    assert np.allclose(sun_position(6, 45, 0, 180), (0, -90), atol=1e-9)
    assert np.allclose(sun_position(12, 45, 0, 180), (45, 0), atol=1e-9)
    assert np.allclose(sun_position(18, 45, 0, 180), (0, 90), atol=1e-9)
    el, az = sun_position(0, 45, 0, 180)
    assert abs(el + 45) < 1e-9 and abs(abs(az) - 180) < 1e-9


def test_the_moon_lights_the_night_opposite_the_sun():
    for hour in (21.0, 0.0, 3.5):
        sun_el, sun_az = sun_position(hour, 45, 0, 180)
        el, az, strength = light_body(hour, 45, 0, 180)
        assert sun_el < 0 and np.allclose(sun_direction(el, az), -sun_direction(sun_el, sun_az), atol=1e-9)
        assert strength == 1.0 or el < 3.0
    assert light_body(6.0, 45, 0, 180)[2] < 1e-12 and light_body(18.0, 45, 0, 180)[2] < 1e-12  # handed over on the horizon


def _day_values(cfg, hour):
    d = daylit(replace(cfg, light=replace(cfg.light, time_of_day=hour)))
    lt = d.light
    light = np.asarray(lt.sun_color) * lt.sun_intensity
    dirn = sun_direction(lt.sun_elevation, lt.sun_azimuth) * lt.sun_intensity
    return np.concatenate(
        [light, dirn, lt.sky_zenith, lt.sky_horizon, lt.sky_ambient, lt.bounce_ambient, [lt.ambient], d.fog.color, d.background.color, lt.albedo]
    )


def test_a_day_has_no_step():
    """Sampled every 10 s of the day, the light (colour and direction times strength: the light
    a surface gets) and every colour move by a small amount per sample, round midnight too; and
    where a step could hide (at every key, and where the sun hands over to the moon) the change
    shrinks with the sampling step, as it does for a continuous function and not for a step."""
    cfg = Config()
    step = 10 / 3600
    hours = np.arange(0.0, 24.0 + step, step)
    vals = np.stack([_day_values(cfg, h) for h in hours])
    jumps = np.abs(np.diff(vals, axis=0)).max(axis=1)
    assert jumps.max() < 0.03, (hours[jumps.argmax()], jumps.max())
    assert np.allclose(vals[0], vals[-1], atol=1e-9)  # 24 h is 0 h
    assert np.ptp(vals, axis=0).max() > 0.5  # and the day does change
    for h0 in [k.hour for k in cfg.day] + [6.0, 18.0]:
        fine = np.stack([_day_values(cfg, h % 24.0) for h in h0 + np.arange(-30, 31) * (0.5 / 3600)])
        assert np.abs(np.diff(fine, axis=0)).max() < 0.002, h0


def test_keys_blend_in_linear_light_round_the_clock():
    a = DayKey(hour=22.0, sky_zenith=(0.0, 0.0, 0.0), ambient=0.0)
    b = DayKey(hour=2.0, sky_zenith=(1.0, 1.0, 1.0), ambient=1.0)
    mid = key_at((a, b), 0.0)  # halfway from 22 h to 2 h, across midnight
    assert abs(mid["ambient"] - 0.5) < 1e-12
    assert np.allclose(mid["sky_zenith"], 0.7353569830524495, atol=1e-9)  # linear 0.5 in sRGB
    assert key_at((a, b), 22.0)["ambient"] == 0.0 and key_at((a, b), 2.0)["ambient"] == 1.0


def test_off_by_default_and_the_pictures_stay():
    cfg = Config()
    assert cfg.light.time_of_day == -1 and daylit(cfg) is cfg


def test_a_preset_edits_the_keys(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(
        "[light]\ntime_of_day = 9\n\n"
        "[[day]]\nhour = 6\nsky_zenith = [0.0, 0.0, 0.0]\n\n"
        "[[day]]\nhour = 12\nsky_zenith = [1.0, 1.0, 1.0]\nfog_color = [1.0, 0.0, 0.0]\n"
    )
    cfg = load_preset(str(p))
    assert len(cfg.day) == 2 and cfg.day[1].fog_color == (1.0, 0.0, 0.0)
    lit = daylit(cfg)
    assert np.allclose(lit.light.sky_zenith, 0.7353569830524495) and lit.fog.color[1] < 0.8


def test_presets_dawn_dusk_night():
    dawn, dusk, night = (daylit(load_preset(n)) for n in ("dawn", "dusk", "night"))
    assert 0 < dawn.light.sun_elevation < 10 and -100 < dawn.light.sun_azimuth < -80  # low in the east (left of ahead)
    assert 0 < dusk.light.sun_elevation < 10 and 80 < dusk.light.sun_azimuth < 100  # low in the west
    moon = night.light
    assert moon.sun_elevation > 15 and moon.sun_intensity < 0.3  # the moon, dim
    assert max(night.light.sky_zenith) < 0.1


def test_defaults_are_a_full_day():
    hours = sorted(k.hour for k in DEFAULT_DAY)
    assert hours[0] == 0.0 and len(hours) == len(set(hours)) and resolve(Config()).day == DEFAULT_DAY
