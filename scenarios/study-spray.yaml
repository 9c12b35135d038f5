# Speed against accuracy of the spray's new knobs: how many super-droplets carry the splash and the
# mist (the water and its momentum are the same: only the sampling changes), whether their sizes are
# drawn or fixed, and how the droplets and the air exchange momentum (point-implicit, explicit, or the
# air not pushed at all; the paper's rule of the voxel velocity as a relaxation rate).
# 6 s of the default scene; errors against 5x finer super-droplets.
study_version: 1
name: spray
base: kegon-falls.yaml
set: [time.end=6.0, output.every=6.0, output.rerun=false]
reference:
  name: splash-0.1kg-mist-4g
  set: [components.spray.params.splash_droplet_mass=0.1, components.spray.params.mist_droplet_mass=0.004]
settings:
  - {name: splash-0.1kg-mist-4g-seed1, set: [components.spray.params.splash_droplet_mass=0.1, components.spray.params.mist_droplet_mass=0.004, seed=1]}  # the reference with another seed: the noise floor
  - {name: splash-0.5kg-mist-20g, set: []}
  - {name: splash-2kg-mist-80g, set: [components.spray.params.splash_droplet_mass=2.0,
                                      components.spray.params.mist_droplet_mass=0.08]}
  - {name: splash-0.5kg-mist-80g, set: [components.spray.params.mist_droplet_mass=0.08]}
  - {name: splash-2kg-mist-20g, set: [components.spray.params.splash_droplet_mass=2.0]}
  - {name: fixed-sizes, set: [components.spray.params.splash_diameter_shape=100.0,
                              components.spray.params.mist_diameter_sigma=0.0,
                              components.spray.params.diameter_distribution=fixed]}
  - {name: explicit-exchange, set: [components.spray.params.exchange=explicit]}
  - {name: one-way-spray, set: [components.spray.params.air_coupling=one-way]}
  - {name: still-air-curtain, set: [components.stream.params.air_coupling=none]}
  - {name: paper-voxel-velocity-1/s, set: [components.cloud.params.spray_velocity_rate=1.0,
                                           components.spray.params.air_coupling=one-way]}
compare:
  measures: [measures.visible_mass, measures.soaring_height, measures.crest_transport, measures.beyond_crest_share]
  absolute: [measures.beyond_crest_share]
  field: cloud.cloud_density
