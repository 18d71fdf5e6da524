"""Routes for the simulated Jackal: grid planning, coverage / landmark goals and a pure-pursuit driver.

Routes are a data-collection autopilot, not the navigation method under study, so they steer on
the robot's true pose. Paths are planned with a safety margin on top of the robot's radius
(falling back to the bare radius for narrow passages) so that pure pursuit, which cuts corners
slightly, does not graze obstacles. Every generator here advances the robot by exactly one
`jackal.step` per yield, so a recorder can sample its sensors once per yield.
"""

from __future__ import annotations

import math
from collections.abc import Generator, Iterator

import cv2
import numpy as np

from recorders.grid_planning import OccupancyGrid, plan_path, segment_free  # noqa: F401 - segment_free re-exported
from recorders.sim.jackal import Jackal, wrap_angle
from recorders.sim.route_names import ROUTES  # noqa: F401 - re-exported
from recorders.sim.scene import World

PLAN_MARGIN_M = 0.12  # extra clearance planned around the robot's radius
GOAL_MARGIN_M = 0.2  # survey goals keep this much more clearance, so a full spin there is safe
LANDMARK_PAUSE_S = 1.0
VIEW_CHOICES = 6  # the views route drives to the nearest of this many random wall views
TURN_IN_PLACE_RAD = math.radians(60.0)


# -- goals ------------------------------------------------------------------------------------------

def _free_centers(grid: OccupancyGrid, mask: np.ndarray | None = None) -> np.ndarray:
    iy, ix = np.nonzero(~grid.occupied if mask is None else mask)
    return grid.center_of(iy, ix)


def _nearest(points: np.ndarray, xy) -> np.ndarray | None:
    if len(points) == 0:
        return None
    return points[int(np.argmin(np.sum((points - np.asarray(xy, float)) ** 2, axis=1)))]


def survey_goals(world: World, radius_m: float, spacing_m: float = 1.5) -> list[tuple[float, float]]:
    """A coverage lattice over the main free region, in boustrophedon order, all reachable from the first.

    Lattice points are moved to the nearest cell with GOAL_MARGIN_M of extra clearance (within half
    a spacing); then goals are added greedily where free cells are still farther than 0.75 spacing
    from every goal (behind obstacles, in corridors), so every reachable free cell is that close."""
    free = world.free_space(radius_m)
    safe = world.free_space(radius_m + GOAL_MARGIN_M)
    n_labels, labels = cv2.connectedComponents((~free.occupied).astype(np.uint8), connectivity=4)
    if n_labels < 2:
        return []
    res = free.resolution_m
    fy, fx = np.nonzero(~free.occupied)
    lo, hi = free.center_of(fy.min(), fx.min()), free.center_of(fy.max(), fx.max())
    counts = np.floor((hi - lo) / spacing_m).astype(int) + 1
    first = lo + 0.5 * ((hi - lo) - (counts - 1) * spacing_m)  # lattice centred on the free extent
    half = int(spacing_m / 2 / res)
    goals: list[tuple[int, int]] = []  # cells
    for j in range(counts[1]):
        for i in range(counts[0]):
            p = first + spacing_m * np.array([i, j])
            (cy,), (cx,) = free.cell_of(p)
            y0, x0 = max(0, cy - half), max(0, cx - half)
            wy, wx = np.nonzero(~safe.occupied[y0:cy + half + 1, x0:cx + half + 1])
            if len(wy):
                k = int(np.argmin((wy + y0 - cy) ** 2 + (wx + x0 - cx) ** 2))
                goals.append((int(wy[k] + y0), int(wx[k] + x0)))
    # the main region is the component holding most lattice goals (the largest one if none)
    if goals:
        main = int(np.bincount([labels[c] for c in goals], minlength=n_labels)[1:].argmax()) + 1
    else:
        main = int(np.bincount(labels.ravel(), minlength=n_labels)[1:].argmax()) + 1
    region = labels == main
    goals = list(dict.fromkeys(c for c in goals if region[c]))
    safe_cells = np.argwhere(region & ~safe.occupied)
    cover = 0.75 * spacing_m / res
    for _ in range(int(region.sum())):  # each round covers at least one more cell
        seeds = np.ones(region.shape, np.uint8)
        for c in goals:
            seeds[c] = 0
        dist = cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) if goals else np.full(
            region.shape, np.inf)
        dist = np.where(region, dist, 0.0)
        worst = np.unravel_index(int(np.argmax(dist)), dist.shape)
        if dist[worst] <= cover:
            break
        c = tuple(int(v) for v in worst)
        if len(safe_cells):
            d2 = np.sum((safe_cells - np.array(c)) ** 2, axis=1)
            k = int(np.argmin(d2))
            if d2[k] <= cover ** 2:
                c = tuple(int(v) for v in safe_cells[k])
        goals.append(c)
    xy = [free.center_of(np.array(c[0]), np.array(c[1])) for c in goals]
    row = [int(round((p[1] - first[1]) / spacing_m)) for p in xy]
    order = sorted(range(len(xy)), key=lambda k: (row[k], xy[k][0] if row[k] % 2 == 0 else -xy[k][0]))
    return [(float(xy[k][0]), float(xy[k][1])) for k in order]


def landmark_goals(world: World, distance_m: float = 1.5,
                   radius_m: float = 0.25) -> list[tuple[float, float, float]]:
    """(x, y, yaw) in front of each landmark, facing it; moved to the nearest free cell when blocked."""
    grid = world.free_space(radius_m)
    centers = None
    out = []
    for lm in world.landmarks:
        x, y, yaw = lm.viewpoint(distance_m)
        if not world.is_free(x, y, radius_m):
            centers = _free_centers(grid) if centers is None else centers
            p = _nearest(centers, (x, y))
            if p is None:
                continue
            x, y = float(p[0]), float(p[1])
            yaw = math.atan2(lm.position[1] - y, lm.position[0] - x)
        out.append((x, y, yaw))
    return out


def wall_view(world: World, rng: np.random.Generator, radius_m: float, near_m: float = 1.0,
              far_m: float = 2.0, tries: int = 2000) -> tuple[float, float, float] | None:
    """A free pose whose heading meets an obstacle between near_m and far_m ahead: what an image goal
    taken in front of a wall or a poster looks like (None when no such pose turns up in `tries`)."""
    for _ in range(tries):
        x, y = world.sample_free(rng, radius_m + 0.1)
        yaw = float(rng.uniform(-math.pi, math.pi))
        hit = next((s for s in np.arange(0.3, far_m + 0.05, 0.05)
                    if not world.is_free(x + s * math.cos(yaw), y + s * math.sin(yaw), 0.0)), None)
        if hit is not None and near_m <= hit <= far_m:
            return x, y, yaw
    return None


def random_goal(world: World, rng: np.random.Generator, radius_m: float) -> tuple[float, float]:
    """A uniformly drawn free cell, preferring cells with the planning margin."""
    safe = world.free_space(radius_m + PLAN_MARGIN_M)
    if (~safe.occupied).any():
        return world.sample_free(rng, radius_m + PLAN_MARGIN_M)
    return world.sample_free(rng, radius_m)


# -- driving ----------------------------------------------------------------------------------------

def _point_at(path: np.ndarray, cum: np.ndarray, s: float) -> np.ndarray:
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(path) - 2))
    seg = cum[i + 1] - cum[i]
    t = 0.0 if seg <= 0 else (s - cum[i]) / seg
    return path[i] + (path[i + 1] - path[i]) * float(np.clip(t, 0.0, 1.0))


def _project(path: np.ndarray, cum: np.ndarray, p: np.ndarray, s_min: float, s_max: float) -> float:
    """Arc length of the point of the path nearest p, searched within [s_min, s_max] (no jumping ahead)."""
    a, b = path[:-1], path[1:]
    d = b - a
    L2 = np.maximum(np.sum(d * d, axis=1), 1e-12)
    t = np.clip(np.sum((p - a) * d, axis=1) / L2, 0.0, 1.0)
    s = np.clip(cum[:-1] + t * np.sqrt(L2), s_min, s_max)
    pts = np.array([_point_at(path, cum, v) for v in s])
    return float(s[int(np.argmin(np.sum((pts - p) ** 2, axis=1)))])


def turn_to(jackal: Jackal, yaw: float, dt: float, rate_rps: float | None = None) -> Iterator[None]:
    """Turn in place to an absolute yaw, landing on it exactly (the last step is shortened in speed)."""
    rate = rate_rps or jackal.config.action_turn_rps
    for _ in range(int(math.pi / (rate * dt)) + 3):
        err = wrap_angle(yaw - jackal.yaw)
        if abs(err) < 1e-6:
            return
        jackal.step(0.0, math.copysign(min(rate, abs(err) / dt), err), dt)
        yield


def spin(jackal: Jackal, dt: float, turn_rad: float = 2.0 * math.pi, rate_rps: float | None = None) -> Iterator[None]:
    """Rotate in place by `turn_rad` (positive = left) at a constant rate (coverage at survey goals)."""
    rate = rate_rps or jackal.config.action_turn_rps
    n = max(1, math.ceil(abs(turn_rad) / (rate * dt) - 1e-9))
    w = turn_rad / (n * dt)
    for _ in range(n):
        jackal.step(0.0, w, dt)
        yield


def follow_path(jackal: Jackal, path: np.ndarray, dt: float, lookahead_m: float = 0.4, speed_mps: float = 0.4,
                final_yaw: float | None = None, *, tolerance_m: float = 0.1, max_collisions: int = 10,
                time_limit_s: float | None = None) -> Generator[None, None, bool]:
    """Pure pursuit along `path` (N, 2) until within `tolerance_m` of its end, then turn to `final_yaw`.

    Turns in place while the lookahead point is more than 60 deg off the heading (and after a
    collision). Gives up after `max_collisions` collisions or the time limit (default: 4x the
    nominal time plus 20 s). Returns True when the end was reached."""
    path = np.asarray(path, float).reshape(-1, 2)
    if len(path) == 1:
        path = np.vstack([path, path])
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    length = float(cum[-1])
    limit = time_limit_s if time_limit_s is not None else 20.0 + 4.0 * length / max(speed_mps, 1e-3)
    max_w = jackal.config.max_turn_rps
    progress, t, hits, turning = 0.0, 0.0, 0, False
    end = path[-1]
    while True:
        p = np.array([jackal.x, jackal.y])
        to_end = float(np.linalg.norm(end - p))
        if to_end < tolerance_m:
            break
        if t >= limit or hits >= max_collisions:
            return False
        progress = _project(path, cum, p, progress, min(length, progress + 2.0 * lookahead_m + 0.5))
        target = _point_at(path, cum, min(length, progress + lookahead_m))
        d = target - p
        dist = float(np.hypot(*d))
        alpha = wrap_angle(math.atan2(d[1], d[0]) - jackal.yaw) if dist > 1e-9 else 0.0
        if abs(alpha) > TURN_IN_PLACE_RAD:
            turning = True
        if turning and abs(alpha) < 1e-3:
            turning = False
        if turning:
            v, w = 0.0, math.copysign(min(max_w, abs(alpha) / dt), alpha)
        else:
            v = min(speed_mps, max(0.1, to_end))
            w = v * 2.0 * math.sin(alpha) / max(dist, 1e-6)
            if abs(w) > max_w:
                v, w = v * max_w / abs(w), math.copysign(max_w, w)
        if jackal.step(v, w, dt):
            hits += 1
            turning = True  # face the lookahead point, then go straight at it
        t += dt
        yield
    if final_yaw is not None:
        yield from turn_to(jackal, final_yaw, dt)
    return True


def drive_to(world: World, jackal: Jackal, goal_xy, dt: float, speed_mps: float,
             final_yaw: float | None = None) -> Generator[None, None, bool | None]:
    """Plan (with the margin, else without) and follow; None when the goal cannot be planned to."""
    r = jackal.config.radius_m
    for margin in (PLAN_MARGIN_M, 0.0):
        path = plan_path(world.free_space(r + margin), (jackal.x, jackal.y), goal_xy)
        if path is not None:
            return (yield from follow_path(jackal, path, dt, speed_mps=speed_mps, final_yaw=final_yaw))
    return None


def _stand(jackal: Jackal, dt: float, seconds: float) -> Iterator[None]:
    for _ in range(max(1, round(seconds / dt))):
        jackal.step(0.0, 0.0, dt)
        yield


def _survey(world: World, jackal: Jackal, rng: np.random.Generator, dt: float, repeat: bool) -> Iterator[None]:
    goals = survey_goals(world, jackal.config.radius_m)
    if not goals:
        return
    k = int(np.argmin([math.hypot(x - jackal.x, y - jackal.y) for x, y in goals]))
    order = goals[k:] + goals[:k]  # start the sweep at the nearest goal
    while True:
        reached_any = False
        for goal in order:
            if (yield from drive_to(world, jackal, goal, dt, jackal.config.action_speed_mps)):
                reached_any = True
                yield from spin(jackal, dt, 2.0 * math.pi, jackal.config.max_turn_rps)
        if not (repeat and reached_any):
            return
        order = order[::-1]


def _random(world: World, jackal: Jackal, rng: np.random.Generator, dt: float, repeat: bool) -> Iterator[None]:
    failures = 0
    while True:
        reached = yield from drive_to(world, jackal, random_goal(world, rng, jackal.config.radius_m), dt,
                                      jackal.config.action_speed_mps)
        if reached is None:
            failures += 1
            if failures >= 20:  # nothing reachable right now: let time pass rather than spin here
                failures = 0
                yield from _stand(jackal, dt, dt)
            continue
        failures = 0
        if reached:
            yield from spin(jackal, dt, float(rng.uniform(-math.pi, math.pi)))


def _landmarks(world: World, jackal: Jackal, rng: np.random.Generator, dt: float, repeat: bool) -> Iterator[None]:
    goals = landmark_goals(world, radius_m=jackal.config.radius_m)
    while True:
        reached_any = False
        for x, y, yaw in goals:
            if (yield from drive_to(world, jackal, (x, y), dt, jackal.config.action_speed_mps, final_yaw=yaw)):
                reached_any = True
                yield from _stand(jackal, dt, LANDMARK_PAUSE_S)
        if not (repeat and reached_any):
            return


def _views(world: World, jackal: Jackal, rng: np.random.Generator, dt: float, repeat: bool) -> Iterator[None]:
    """Goal-like views: the landmarks' viewpoints, then random free poses facing a wall 1-2 m ahead,
    driven to and held for a pause each (training data for the views navigation's goal images show)."""
    r = jackal.config.radius_m
    goals = iter(landmark_goals(world, radius_m=r))
    failures = 0
    while failures < 20:
        pose = next(goals, None)
        if pose is None:  # the nearest of a few wall views, so that most frames are views, not drives there
            views = [v for v in (wall_view(world, rng, r) for _ in range(VIEW_CHOICES)) if v is not None]
            if not views:
                return
            pose = min(views, key=lambda v: math.hypot(v[0] - jackal.x, v[1] - jackal.y))
        reached = yield from drive_to(world, jackal, pose[:2], dt, jackal.config.action_speed_mps, final_yaw=pose[2])
        failures = failures + 1 if reached is None else 0
        if reached:
            yield from _stand(jackal, dt, LANDMARK_PAUSE_S)


def route_commands(world: World, jackal: Jackal, route: str, rng: np.random.Generator, dt: float, *,
                   repeat: bool = True) -> Iterator[None]:
    """Drive `jackal` along a named route, one control step per yield; the caller stops it after N seconds.

    'survey': survey goals in sweep order, a 360 deg spin at each; 'random': random reachable goals,
    a random turn at each, forever; 'landmarks': each landmark's viewpoint, facing it, 1 s pause;
    'views': the landmarks' viewpoints, then random poses facing a wall 1-2 m ahead, 1 s pause at each.
    Finite tours repeat (the survey sweeps back) while `repeat`, so they fill any duration; a tour
    ends when none of its goals can be reached."""
    routes = {"survey": _survey, "random": _random, "landmarks": _landmarks, "views": _views}
    if route not in routes:
        raise ValueError(f"unknown route {route!r}; routes: {', '.join(ROUTES)}")
    if route == "landmarks" and not world.landmarks:
        raise ValueError(f"world {world.name!r} has no landmarks for the 'landmarks' route")
    return routes[route](world, jackal, rng, dt, repeat)
