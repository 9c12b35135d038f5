# The default scene (`kegon run` with no argument): a 100 m fall into a basin with a 40 m rock in
# front, all five components coupled, 15 s of simulated time in about a minute on 2 cores.
#
# Resolution chosen for that budget: stream parcels of 0.5 m (about 900 in flight, 3 SPH substeps per
# window), a 48 x 32 x 40 cloud grid over the 240 x 160 x 200 m domain (5 m voxels), 20 ms windows.
# A winter morning: air at -5 degC, the spray air warmed 6 K towards the water, so the cloud is buoyant
# (balanced model); 0.5 mm droplets drive the air down the fall and out along the basin floor.
schema_version: 1
name: kegon-falls
description: A 100 m fall into a basin with a 40 m rock in front; all five components coupled.
seed: 0
time: {end: 15.0, window: 0.02}
coupling: {scheme: gauss-seidel, order: [terrain, atmosphere, stream, spray, cloud, measures]}
output: {every: 0.5}
components:
  terrain:
    impl: basin-rock
    params: {rock: {toe_x: 70.0, width: 110.0, height: 40.0, slope_deg: 60.0}}
  atmosphere:
    impl: vapor-density
    params: {buoyancy_model: balanced, surface_temperature: -5.0, surface_vapor_pressure: 3.2}
  stream:
    impl: sph
    params: {spacing: 0.5, flow_rate: 24.0, lip_width: 8.0, entry_velocity: 2.0, max_particles: 40000,
             prefill: true, air_coupling: two-way}
  spray:
    impl: drag-particles
    params: {droplets_per_particle: 16, diameter: 5.0e-4, lifetime: 3.0, max_particles: 100000,
             air_viscosity: 1.69e-5}
  cloud:
    impl: stable-fluids
    params: {grid: [48, 32, 40], beta: 500.0, cloud_lifetime: 10.0}
  measures:
    kind: analysis
    impl: cloud-measures
