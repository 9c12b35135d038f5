"""The spray's ports: the stream's isolated parcels and impacts, the cloud's grid and air, the terrain in;
eq 20's counts, the spray's velocity and drag per voxel, and the droplets out."""

from __future__ import annotations

from kegon.framework.core import Display, geometry, grid_field, particles

from .sources import MIST, SHED, SPLASH

KINDS = {SHED: "shed", SPLASH: "splash", MIST: "mist"}  # droplet kind codes and their names

INPUTS = (
    particles(
        "isolated_id", group="isolated", dtype="int64", description="stable ids of the stream's isolated parcels"
    ),
    particles("isolated_position", "m", group="isolated", vector=True),
    particles("isolated_velocity", "m s-1", group="isolated", vector=True),
    particles(
        "isolated_mass",
        "kg",
        group="isolated",
        required=False,
        description="water of each isolated parcel (not connected: a shed droplet is one drop)",
    ),
    particles(
        "impact_position",
        "m",
        group="impacts",
        vector=True,
        required=False,
        description="where stream parcels reached the pool this window",
    ),
    particles("impact_velocity", "m s-1", group="impacts", vector=True, required=False),
    particles("impact_mass", "kg", group="impacts", required=False),
    geometry("cloud_grid", "the cloud's cell-centred core.Grid: the spray's domain and deposit grid"),
    grid_field(
        "air_velocity",
        "m s-1",
        vector=True,
        lag=True,
        initial=0.0,
        required=False,
        description="u_a of eq 18 at the cloud's cell centres (zero when not connected)",
    ),
    grid_field(
        "air_density",
        "kg m-3",
        required=False,
        description="ρ_a per voxel: drag and the air's mass (the parameter where not connected)",
    ),
    geometry("solid", "terrain (core.SolidGeometry): droplets entering it are removed", required=False),
)
OUTPUTS = (
    grid_field(
        "spray_count",
        "1",
        long_name="spray particles per voxel n(x) of eq 20",
        description="the droplets' cross-section per voxel in units of count_cross_section",
    ),
    grid_field(
        "spray_velocity",
        "m s-1",
        vector=True,
        long_name="mean spray droplet velocity per voxel",
        description="mass-weighted mean velocity of the droplets in each voxel (0 where empty)",
    ),
    grid_field(
        "spray_drag",
        "N m-3",
        vector=True,
        long_name="force of the spray on the air per volume",
        description="the reaction of eq 18 averaged over the window (zero with one-way coupling)",
    ),
    grid_field("droplet_water", "kg m-3", long_name="spray water per volume"),
    particles(
        "droplet_position",
        "m",
        group="droplets",
        vector=True,
        dtype="float32",
        view="points",
        color_by="droplet_kind",
        display=Display(label="spray droplets", color=(232, 244, 255)),
    ),
    particles("droplet_velocity", "m s-1", group="droplets", vector=True, dtype="float32"),
    particles("droplet_age", "s", group="droplets", dtype="float32"),
    particles("droplet_diameter", "m", group="droplets", dtype="float32"),
    particles(
        "droplet_mass", "kg", group="droplets", dtype="float32", description="water carried by the super-droplet"
    ),
    particles(
        "droplet_kind",
        "1",
        group="droplets",
        dtype="int8",
        description="0 shed, 1 splash, 2 mist",
        attrs={"flag_values": tuple(KINDS), "flag_meanings": " ".join(KINDS.values())},
    ),
)
