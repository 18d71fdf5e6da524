"""The leakage guard: the evaluation sessions (lab, corridor, tum_fr3_teddy_*) are never trained on.

A session is recognised by what it is, not by its file name alone: the simulator's world in the session
header, or the data set folder it was imported from, matched as whole names.
"""

from __future__ import annotations

import re
from pathlib import Path

from recorders.session.info import SessionInfo

EVALUATION_WORLDS = ("lab", "corridor")
# whole data set names: TUM's own folder name and this workbench's cut of it
EVALUATION_DATASETS = re.compile(r"^(tum_fr3_teddy(_\d+)?|rgbd_dataset_freiburg3_teddy(_validation)?)$")


def refuse_evaluation_sessions(paths: "list[Path] | tuple[Path, ...]") -> None:
    """UserInputError naming the first training session that is an evaluation session."""
    from recorders.errors import UserInputError
    from recorders.session.reader import SessionReader

    for path in paths:
        with SessionReader(path) as reader:
            name = evaluation_name(reader.info, path)
        if name is not None:
            raise UserInputError(path, f"is the evaluation session {name!r}: evaluation sessions are never trained on")


def simulated_world(info: SessionInfo) -> str | None:
    """The simulator's world a session was driven in (e.g. 'lab', 'apartment:3'); None for real data."""
    world = re.search(r"\bworld=(\S+)", info.source) if info.source_kind == "sim" else None
    return world.group(1) if world else None


def evaluation_name(info: SessionInfo, path: str | Path) -> str | None:
    """The evaluation session this one is (e.g. 'lab', 'tum_fr3_teddy_200'), or None."""
    world = simulated_world(info)
    if world in EVALUATION_WORLDS:
        return world
    names = [Path(path).stem]
    if info.source and info.source_kind != "sim":
        names.append(Path(info.source.rstrip("/")).name)
    for name in names:
        if EVALUATION_DATASETS.match(name):
            return name
    return None
