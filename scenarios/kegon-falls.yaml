# The default scene (`kegon run` with no argument): a 100 m fall 30 m wide into a plunge pool with a
# 20 m rock in front (the paper's Fig. 4 a1), all five components coupled both ways, 15 s in about two
# minutes on 2 cores.
#
# Geometry (the paper gives 80^3 voxels, a rock 110 m wide and 20/40/60 m high with a 60 degree face,
# no distances): the sheet is the paper-scale scene's 30 m at a fifth of its flow (90 m3/s); the rock's
# toe stands 25 m in front of the wall, inside the reach of the spray wind. The falling curtain drags
# the air down and out along the pool's floor; that jet is what carries the cloud to the rock, and it
# has spent itself (0.5 m/s) 45 m from the wall, where a rock 50 m from the wall would stand (measured).
# The rock is the lowest of Fig. 4, the one whose crest the spray wind clears: the cloud crosses it;
# behind 40 m and 60 m rocks it stays in the pool (scenarios/fig4-*.yaml, README).
# Resolution for the time budget: stream parcels of 0.5 m (about 3,300 in flight, prefilled, so the
# run starts with the fall in steady state), a 48 x 32 x 40 cloud grid over the 240 x 160 x 200 m domain
# (5 m voxels), 20 ms windows. The falling water is broken up into drops: eq 16 with 5 cm drops, not
# the 0.6 m sphere of a parcel (a 100 m fall arrives as spray). A winter morning: air at -5 degC.
# Buoyancy comes from what is in the voxel (vapour, eq 30); no temperature offset.
schema_version: 1
name: kegon-falls
description: A 100 m fall into a plunge pool with a 20 m rock in front; all five components coupled.
seed: 0
time: {end: 15.0, window: 0.02}
coupling: {scheme: gauss-seidel, order: [terrain, atmosphere, stream, spray, cloud, measures]}
output: {every: 0.5}
components:
  terrain:
    impl: basin-rock
    params: {rock: {toe_x: 45.0, width: 110.0, height: 20.0, slope_deg: 60.0}}
  atmosphere:
    impl: vapor-density
    params: {buoyancy_model: balanced, surface_temperature: -5.0, surface_vapor_pressure: 3.2}
  stream:
    impl: sph
    params: {spacing: 0.5, flow_rate: 90.0, lip_width: 30.0, entry_velocity: 2.0, max_particles: 40000,
             prefill: true, air_coupling: two-way, drag_diameter: 0.05}
  spray:
    impl: drag-particles
    params: {droplets_per_particle: 16, diameter: 5.0e-4, lifetime: 3.0, max_particles: 150000,
             mist_droplet_mass: 0.05, air_viscosity: 1.69e-5}
  cloud:
    impl: stable-fluids
    params: {grid: [48, 32, 40], beta: 500.0, cloud_lifetime: 10.0}
  measures:
    kind: analysis
    impl: cloud-measures
