"""Where ``pinbal reproduce`` keeps its results: OUT/cache/<body>_foot<f>/<forward|backward>/
<push>_<controller>.* (``task_dir``, ``push_name``); ``direction_label``, a direction as the tables
and progress lines write it; ``body_label``, a body as file names write it.
"""
from __future__ import annotations

import hashlib
from pathlib import Path


def direction_label(direction: float) -> str:
    """'fwd' for a forward (positive) push or direction, 'bwd' for a backward one."""
    return "fwd" if direction > 0 else "bwd"


def body_label(body: str) -> str:
    """A body as file names write it: a built-in or example-robot-data name as it is, a URDF by its
    file's name (``mybody.urdf``). ``body`` is the body's identity (``Body.source``, what the rows'
    ``body`` holds) or the name or path it was loaded by: both give the same label."""
    return Path(body).name


def task_dir(out: Path, body: str, foot: float, direction: int, support: str = "box", friction: float = 0.8) -> Path:
    """The cache folder of one ``pinbal reproduce`` task (body, foot scale, direction); the contact
    support's results (``pinbal.model.contact``) apart from the box's, by friction. A URDF body's folder
    carries its file's content digest (``content_tag``)."""
    tag = "" if support == "box" else f"_contact_mu{friction:g}"
    folder = f"{body_label(body)}{content_tag(body)}_foot{foot:g}{tag}"
    return Path(out) / "cache" / folder / ("forward" if direction > 0 else "backward")


def content_tag(body: str) -> str:
    """'' for a named body; for a URDF file, '-' and the first 10 hex digits of the SHA-256 of its
    bytes, so that the same file edited, or another file of the same name, has a cache of its own."""
    path = Path(body)
    if path.suffix.lower() != ".urdf" or not path.is_file():
        return ""
    return "-" + hashlib.sha256(path.read_bytes()).hexdigest()[:10]


def push_name(push: float) -> str:
    """A push as the cache's file names write it: sign, three decimals (+17.500)."""
    return f"{push:+07.3f}"
