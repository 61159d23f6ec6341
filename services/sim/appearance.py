"""How a world looks, drawn from its seed: fruit colours and skins, foliage, bark, soil, the
backdrop beyond the row, and the light.

Geometry lives in the world file; looks do not, so a world file stays what the planners read and
the same seed always looks the same. Each world draws from its own stream (`SeedSequence((seed,
APPEARANCE_STREAM))`), so adding a look never moves a fruit.

Fruit skins are small textures: a ground colour from red through orange to yellow, a blush of a
second colour over part of some (bicoloured apples), and speckle, so a detector cannot key on one
RGB value. PyBullet wraps a texture's columns round the sphere's axis.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

from schemas.world import World

APPEARANCE_STREAM = 0x0A99EA
SKIN_SIZE_PX = 64
BICOLOURED_SHARE = 0.35


@dataclass(frozen=True)
class Light:
    """PyBullet TinyRenderer's light: where it shines from and how strongly."""

    direction: tuple[float, float, float]
    colour: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float


@dataclass(frozen=True)
class Appearance:
    light: Light
    soil: tuple[float, float, float, float]
    backdrop: tuple[float, float, float, float]
    bark: tuple[float, float, float, float]
    leaves: list[tuple[float, float, float, float]]  # one per clump, in world order
    fruit_skins: dict[str, np.ndarray]  # fruit id -> texture


def draw_appearance(world: World) -> Appearance:
    rng = np.random.default_rng(np.random.SeedSequence((world.seed, APPEARANCE_STREAM)))
    light = _light(rng)
    soil = (*_hsv(rng.uniform(0.05, 0.12), rng.uniform(0.25, 0.55), rng.uniform(0.3, 0.6)), 1.0)
    backdrop = (*_hsv(rng.uniform(0.2, 0.6), rng.uniform(0.15, 0.5), rng.uniform(0.45, 0.85)), 1.0)
    bark = (*_hsv(rng.uniform(0.05, 0.1), rng.uniform(0.4, 0.7), rng.uniform(0.2, 0.45)), 1.0)
    leaf_hue, leaf_value = rng.uniform(0.22, 0.36), rng.uniform(0.35, 0.6)
    leaves = [(*_hsv(leaf_hue + rng.uniform(-0.03, 0.03), rng.uniform(0.5, 0.8),
                     leaf_value * rng.uniform(0.8, 1.2)), 1.0)
              for tree in world.trees for _ in tree.foliage]
    skins = {fruit.id: _fruit_skin(rng) for fruit in world.fruits}
    return Appearance(light, soil, backdrop, bark, leaves, skins)


def _light(rng: np.random.Generator) -> Light:
    elevation = rng.uniform(0.5, 1.3)
    azimuth = rng.uniform(0, 2 * np.pi)
    direction = (np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                 np.sin(elevation))
    warmth = rng.uniform(-0.08, 0.08)
    colour = (1.0, 1.0 - abs(warmth) / 2, 1.0 - warmth)
    return Light(tuple(float(v) for v in direction), tuple(float(v) for v in colour),
                 ambient=float(rng.uniform(0.45, 0.7)), diffuse=float(rng.uniform(0.3, 0.6)),
                 specular=float(rng.uniform(0.0, 0.2)))


def _fruit_skin(rng: np.random.Generator) -> np.ndarray:
    """Red (hue 0) through orange to yellow (hue ~0.15), and on some a blush of another."""
    ground = _hsv(rng.uniform(-0.01, 0.16), rng.uniform(0.7, 0.95), rng.uniform(0.6, 0.95))
    skin = _speckled(rng, ground, 0.06)
    if rng.uniform() < BICOLOURED_SHARE:
        blush = np.array(_hsv(rng.uniform(-0.02, 0.04), rng.uniform(0.75, 0.95),
                              rng.uniform(0.5, 0.8))) * 255
        v = np.linspace(0.0, 1.0, SKIN_SIZE_PX)[None, :, None]
        edge = rng.uniform(0.3, 0.7)
        weight = np.clip((v - edge) / 0.15 + 0.5, 0.0, 1.0)
        skin = (skin * (1 - weight) + blush * weight).astype(np.uint8)
    return skin


def _speckled(rng: np.random.Generator, rgb: tuple[float, float, float],
              amount: float) -> np.ndarray:
    base = np.array(rgb) * 255
    noise = rng.normal(0.0, amount * 255, (SKIN_SIZE_PX, SKIN_SIZE_PX, 1))
    return np.clip(base + noise, 0, 255).astype(np.uint8)


def _hsv(h: float, s: float, v: float) -> tuple[float, float, float]:
    r, g, b = colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1)))
    return (r, g, b)
