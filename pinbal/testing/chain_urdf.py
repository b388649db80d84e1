"""Write URDFs of planar chains that obey pinbal's body conventions (for tests)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def chain_urdf(lengths, masses, push_link: int, push_height: float, limits, efforts,
               foot_length: float = 0.2) -> str:
    """A chain of thin rods standing on a foot, joints about 0 -1 0, push site on ``push_link``."""
    links = [
        '<link name="foot"><collision><origin xyz="0 0 -0.02"/>'
        f'<geometry><box size="{foot_length} 0.1 0.04"/></geometry></collision></link>'
    ]
    parent, offset = "foot", 0.0
    for i, (length, mass, (lower, upper), effort) in enumerate(zip(lengths, masses, limits, efforts)):
        inertia = mass * length**2 / 12.0
        links.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 {offset}"/><axis xyz="0 -1 0"/>'
            f'<limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="100"/></joint>'
            f'<link name="l{i}"><inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>'
            f'<inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="1e-6"/></inertial>'
            f'<visual><origin xyz="0 0 {length / 2}"/><geometry><cylinder radius="0.03" length="{length}"/>'
            f"</geometry></visual></link>"
        )
        parent, offset = f"l{i}", length
    links.append(
        f'<joint name="push_site" type="fixed"><parent link="l{push_link}"/><child link="push"/>'
        f'<origin xyz="0 0 {push_height}"/></joint><link name="push"/>'
    )
    return '<?xml version="1.0"?><robot name="chain">' + "".join(links) + "</robot>"


def random_chain(path: Path, rng: np.random.Generator, n_links: int) -> Path:
    """A random chain of n_links rods with random lengths, masses, limits and push site."""
    lengths = rng.uniform(0.3, 1.2, n_links)
    masses = rng.uniform(2.0, 40.0, n_links)
    limits = [(-rng.uniform(0.2, 1.5), rng.uniform(0.1, 1.5)) for _ in range(n_links)]
    efforts = rng.uniform(50.0, 500.0, n_links)
    push_link = int(rng.integers(n_links))
    path.write_text(chain_urdf(lengths, masses, push_link, rng.uniform(0, lengths[push_link]), limits, efforts))
    return path
