"""The obstacles a scene can name, one entry each: the scene table, its keys with their
checks and defaults, and how the obstacle is built.

This table drives the schema (the allowed keys), the validation and the construction of
every obstacle; adding a kind of obstacle is adding one :class:`ObstacleKind` to
:data:`OBSTACLE_KINDS`.
"""

from dataclasses import dataclass

import numpy as np

from ..study.parameters import ConfinementParameters
from .values import check_keys, check_number, check_tables, check_vector

__all__ = ["Key", "ObstacleKind", "OBSTACLE_KINDS"]


@dataclass(frozen=True)
class Key:
    """One key of an obstacle's table.

    Attributes
    ----------
    name : str
    check : callable
        ``check(scene, path, value)``: raises the scene's error, or returns the value to
        build with.
    required : bool
    default : object
        The value built with when the key is absent (``None``: absent).
    """

    name: str
    check: object
    required: bool = False
    default: object = None


@dataclass(frozen=True)
class ObstacleKind:
    """A kind of obstacle: a one-sided constraint on the gel's boundary vertices.

    Attributes
    ----------
    table : str
        Its table in a scene: ``[[table]]``, or ``[table]`` when ``single``.
    keys : tuple of Key
    build : callable
        ``build(values, reference, progress)`` -> the obstacle (a level-set potential), from
        the checked ``values`` of the keys, the reference mesh and whether to show progress.
    single : bool
        At most one, in a ``[table]`` (not an array of tables).
    check : callable, optional
        ``check(scene, path, table)``: rules across keys, checked before the keys' own.
    missing : str
        The error for a required key that is absent (``{table}`` and ``{key}`` filled in).
    label : callable
        What the summary's ``built`` calls a built obstacle (default ``repr``).
    size : callable, optional
        ``size(values)`` -> its smallest radius, which the gel's surface must resolve (None
        for a flat obstacle).
    """

    table: str
    keys: tuple
    build: object
    single: bool = False
    check: object = None
    missing: str = "a {table} needs {key}"
    label: object = repr
    size: object = None

    @property
    def key_names(self):
        """The keys its table allows."""
        return {k.name for k in self.keys}

    def tables(self, scene):
        """``[(path, table)]`` of this kind in ``scene``, each table's keys checked."""
        if not self.single:
            return [((self.table, i), t) for i, t in enumerate(check_tables(scene, self.table, self.key_names))]
        if self.table not in scene.data:
            return []
        check_keys(scene, (self.table,), scene.data[self.table], self.key_names)
        return [((self.table,), scene.data[self.table])]

    def values(self, scene, path, table):
        """The checked value of every key of ``table`` (defaults for absent ones)."""
        if self.check is not None:
            self.check(scene, path, table)
        for key in self.keys:
            if key.required and key.name not in table:
                raise scene.error(path, self.missing.format(table=self.table, key=key.name))
        return {key.name: key.check(scene, path + (key.name,), table[key.name]) if key.name in table else key.default
                for key in self.keys}


# -- the checks its keys use --------------------------------------------------------------
def _point(scene, path, value):
    return check_vector(scene, path, value)


def _direction(scene, path, value):
    return check_vector(scene, path, value, nonzero=True)


def _radii(scene, path, value):
    return check_vector(scene, path, value, positive=True)


def _positive(scene, path, value):
    return check_number(scene, path, value, low=0.0)


def _any_number(scene, path, value):
    return check_number(scene, path, value)


def _count(scene, path, value):
    return check_number(scene, path, value, low=1, low_open=False, integer=True)


def _placement(scene, path, value):
    if value not in ("shell", "random"):
        raise scene.error(path, f"must be 'shell' (the Thomson problem on the shell touching the gel) or 'random' "
                                f"(a random non-overlapping packing around it), got {value!r}")
    return value


def _seed(scene, path, value):
    return check_number(scene, path, value, low=0, low_open=False, integer=True)


def _exponent(scene, path, value):
    return check_number(scene, path, value, low=2, low_open=False)


def _centers(scene, path, value):
    if not isinstance(value, list) or not value:
        raise scene.error(path, "must be a non-empty list of [x, y, z] centres")
    return [check_vector(scene, path, c) for c in value]


def _one_placement(scene, path, table):
    if ("count" in table) == ("centers" in table):
        raise scene.error(path, "give exactly one of count or centers")


# -- how each is built --------------------------------------------------------------------
def _beads(values, reference, progress):
    from ..beads import place_beads
    from ..obstacles import Beads
    from ..progress import StageProgress

    radius = float(values["radius"])
    if values["centers"] is not None:
        from ..beads import warn_if_overlapping

        centers = np.array(values["centers"], dtype=float)
        warn_if_overlapping(centers, radius)
    else:
        # on the shell around the gel as meshed
        R = float(np.linalg.norm(reference.vertices[reference.boundary(0)], axis=1).max())
        with StageProgress("beads", None, progress):
            if values["placement"] == "random":
                from ..beads import random_packing

                centers = random_packing(int(values["count"]), radius, R, values["thickness"], seed=int(values["seed"]))
            else:
                centers = place_beads(int(values["count"]), radius, R, seed=int(values["seed"]))
    if values["stiffness"] is not None:
        from ..movable_beads import TetheredBeads

        return TetheredBeads(centers, radius, float(values["stiffness"]))
    return Beads(centers, radius)


def _beads_label(beads):
    return f"Beads({len(beads.centers)}, radius={beads.radius:g})"


def _wall(values, reference, progress):
    from ..obstacles import Plane

    return Plane(values["normal"], values["offset"])


def _sphere(values, reference, progress):
    from ..obstacles import Sphere

    return Sphere(values["center"], values["radius"])


def _ellipsoid(values, reference, progress):
    from ..obstacles import Ellipsoid

    return Ellipsoid(values["center"], values["radii"])


def _superellipsoid(values, reference, progress):
    from ..obstacles import Superellipsoid

    return Superellipsoid(values["center"], values["radii"], n=values["n"])


def _radius(values):
    return float(values["radius"])


def _smallest_radius(values):
    return float(min(values["radii"]))


#: table name -> :class:`ObstacleKind`, in the order the obstacles are built and constrained
OBSTACLE_KINDS = {kind.table: kind for kind in (
    ObstacleKind("beads", (Key("radius", _positive, required=True), Key("count", _count), Key("centers", _centers),
                           Key("seed", _seed, default=ConfinementParameters.defaults()["seed"]),
                           Key("stiffness", _positive), Key("placement", _placement, default="shell"),
                           Key("thickness", _positive)),
                 _beads, single=True, check=_one_placement, missing="beads need a {key}", label=_beads_label,
                 size=_radius),
    ObstacleKind("wall", (Key("normal", _direction, required=True), Key("offset", _any_number, required=True)),
                 _wall),
    ObstacleKind("sphere", (Key("center", _point, required=True), Key("radius", _positive, required=True)),
                 _sphere, size=_radius),
    ObstacleKind("ellipsoid", (Key("center", _point, required=True), Key("radii", _radii, required=True)),
                 _ellipsoid, size=_smallest_radius),
    ObstacleKind("superellipsoid", (Key("center", _point, required=True), Key("radii", _radii, required=True),
                                    Key("n", _exponent, default=4)),
                 _superellipsoid, size=_smallest_radius),
)}
