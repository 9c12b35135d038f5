"""The ``terrain.basin-rock`` component: parameters, validation and the static ``solid`` output."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from kegon.framework.core import Component, Parameters, geometry, param

from .geometry import BasinRockSolid, rock_run

PositiveLength = Annotated[float, Field(gt=0)]


class RockParameters(Parameters):
    """The block of rock in front of the basin (Fig. 3): sloped front face towards the fall (-x),
    flat top ``width`` wide, vertical back face; it stands on the basin floor and spans the domain in y."""

    toe_x: float = param(
        70.0, units="m", gt=0, description="x of the foot of the rock's front face (the wall is at low x)"
    )
    width: float = param(
        110.0, units="m", gt=0, description="width of the flat top along x (the paper's Width; 110 m in Fig. 4 b)"
    )
    height: float = param(
        40.0,
        units="m",
        ge=0,
        description="height of the rock top above the basin floor (the paper's Height); 0 means no rock",
    )
    slope_deg: float = param(
        60.0,
        units="degree",
        gt=0,
        le=90,
        description="inclination of the front face from the horizontal, in (0, 90]; "
        "90 is a vertical face (60 in Fig. 4 a)",
    )


class BasinRockTerrain(Component):
    """Terrain of the paper's Fig. 3: the wall behind the fall, the basin floor and pool, a rock block.

    Conventions: z up, domain from (0, 0, 0) to ``domain_size``; the wall fills x < ``wall_thickness``
    up to the lip at ``floor_height + lip_height``; the lip edge runs along y at the wall's top front
    edge and ``lip`` is its centre. The basin floor is a slab up to ``floor_height``; the pool surface
    is ``pool_depth`` above it. The rock's front face starts at ``rock.toe_x`` on the floor and rises
    towards +x at ``rock.slope_deg``, then a flat top ``rock.width`` wide and a vertical back face.
    Every piece spans the whole domain in y and continues beyond the domain on its open sides.

    The default scene: a 100 m fall in a 240 x 160 x 200 m box, basin floor at 5 m, pool 3 m deep,
    a 40 m rock with a 60° front face 50 m in front of a 20 m thick wall and a 110 m wide top.

    Output ``solid`` (geometry): signed distance (exact outside the solid; inside the minimum over the
    convex pieces, a bound on the depth), outward normals, occupancy and distance on any Grid, a mesh.
    """

    kind = "terrain"
    impl = "basin-rock"

    class Parameters(Parameters):
        domain_size: tuple[PositiveLength, PositiveLength, PositiveLength] = param(
            (240.0, 160.0, 200.0), units="m", description="box size (x, y, z) of the scene, from the origin"
        )
        wall_thickness: float = param(
            20.0,
            units="m",
            gt=0,
            description="x extent of the wall inside the domain; its face is the plane the water falls along",
        )
        lip_height: float = param(100.0, units="m", gt=0, description="height of the lip above the basin floor")
        floor_height: float = param(5.0, units="m", ge=0, description="z of the basin floor")
        pool_depth: float = param(3.0, units="m", ge=0, description="depth of the pool above the basin floor")
        rock: RockParameters = param(RockParameters(), description="the rock block in front of the basin")

        @model_validator(mode="after")
        def _check_scene(self):
            lx, _, lz = self.domain_size
            problems = []
            if self.wall_thickness >= lx:
                problems.append(f"wall_thickness = {self.wall_thickness} m must be less than domain_size[0] = {lx} m")
            if self.floor_height >= lz:
                problems.append(f"floor_height = {self.floor_height} m must be below the domain top {lz} m")
            lip_z = self.floor_height + self.lip_height
            if lip_z >= lz:
                problems.append(
                    f"lip_height = {self.lip_height} m puts the lip at z = {lip_z} m, at or above "
                    f"the domain top {lz} m: lower lip_height or raise domain_size[2]"
                )
            if self.pool_depth >= self.lip_height:
                problems.append(f"pool_depth = {self.pool_depth} m must be below lip_height = {self.lip_height} m")
            rock = self.rock
            if rock.height > 0.0:
                top = self.floor_height + rock.height
                if top >= lz:
                    problems.append(
                        f"rock.height = {rock.height} m puts the rock top at z = {top} m, at or "
                        f"above the domain top {lz} m: allowed 0 <= rock.height < "
                        f"{lz - self.floor_height} m"
                    )
                if rock.toe_x <= self.wall_thickness:
                    problems.append(
                        f"rock.toe_x = {rock.toe_x} m overlaps the wall (x < wall_thickness = "
                        f"{self.wall_thickness} m): place the rock at rock.toe_x > "
                        f"{self.wall_thickness} m"
                    )
                back = rock.toe_x + rock_run(rock) + rock.width
                if back > lx:
                    problems.append(
                        f"the rock's back face at x = {back:.6g} m (rock.toe_x + rock.height / "
                        f"tan(rock.slope_deg) + rock.width) lies beyond the domain end "
                        f"{lx} m: reduce rock.width, rock.toe_x or rock.height, steepen "
                        f"rock.slope_deg, or enlarge domain_size[0]"
                    )
            if problems:
                raise ValueError("; ".join(problems))
            return self

    inputs = ()
    outputs = (
        geometry(
            "solid",
            description="terrain solid: signed distance and normal at points, "
            "occupancy and distance on a Grid, mesh, lo/hi/lip/pool_level",
            long_name="terrain around the basin",
        ),
    )

    def setup(self, context):
        super().setup(context)
        self.solid = BasinRockSolid(self.params)

    def do_step(self, t, dt):
        pass  # the terrain is static

    def get_outputs(self, names=None):
        return {"solid": self.solid}

    def compile(self):
        """The point query's kernel: consumers query a few points per step (one thread) or many at once."""
        self.solid.compile()
