"""The simulator's worlds: `lab` and `corridor` for evaluation, seeded apartments and hallways for training."""

from __future__ import annotations

from recorders.sim.scene import World

WORLD_NAMES = ("lab", "corridor", "apartment:SEED", "hallway:SEED")


def make_world(name: str) -> World:
    """`lab`, `corridor`, `apartment:SEED` or `hallway:SEED` (seeded random worlds, for training data)."""
    if name == "lab":
        from recorders.sim.worlds.lab import make_lab

        return make_lab()
    if name == "corridor":
        from recorders.sim.worlds.corridor import make_corridor

        return make_corridor()
    if name.startswith("apartment:") and name.split(":", 1)[1].isdigit():
        from recorders.sim.worlds.apartment import make_apartment

        return make_apartment(int(name.split(":", 1)[1]))
    if name.startswith("hallway:") and name.split(":", 1)[1].isdigit():
        from recorders.sim.worlds.hallway import make_hallway

        return make_hallway(int(name.split(":", 1)[1]))
    raise ValueError(f"unknown world {name!r}; expected one of {', '.join(WORLD_NAMES)}")
