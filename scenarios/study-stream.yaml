# Speed against accuracy of the stream and spray resolution: parcel size, the substep limit (CFL
# number), SPH or ballistic, and the spray cap.
study_version: 1
name: stream
base: kegon-falls.yaml
set: [time.end=6.0, output.every=6.0, output.rerun=false]
reference:
  name: sph-0.3m-cfl0.2
  set: [components.stream.params.spacing=0.3, components.stream.params.cfl=0.2]
settings:
  - {name: sph-0.3m-cfl0.2-seed1, set: [components.stream.params.spacing=0.3, components.stream.params.cfl=0.2, seed=1]}  # the reference with another seed: the noise floor
  - {name: sph-1.0m, set: [components.stream.params.spacing=1.0]}
  - {name: sph-0.7m, set: [components.stream.params.spacing=0.7]}
  - {name: sph-0.5m, set: []}
  - {name: sph-0.3m, set: [components.stream.params.spacing=0.3]}
  - {name: sph-0.5m-cfl0.8, set: [components.stream.params.cfl=0.8]}
  - {name: ballistic-0.5m, set: [components.stream.impl=ballistic]}
  - {name: ballistic-0.3m, set: [components.stream.impl=ballistic, components.stream.params.spacing=0.3]}
  - {name: sph-0.5m-spray-cap-5000, set: [components.spray.params.max_particles=5000]}
compare:
  measures: [measures.visible_mass, measures.soaring_height, measures.crest_transport, measures.beyond_crest_share]
  absolute: [measures.beyond_crest_share]
  field: cloud.cloud_density
