# Speed against accuracy of the coupling: scheme, order and window.
study_version: 1
name: coupling
base: kegon-falls.yaml
set: [time.end=6.0, output.every=6.0, output.rerun=false]
reference:
  name: gauss-seidel-5ms
  set: [time.window=0.005]
settings:
  - {name: gauss-seidel-5ms-seed1, set: [time.window=0.005, seed=1]}  # the reference with another seed: the noise floor
  - {name: gauss-seidel-10ms, set: [time.window=0.01]}
  - {name: gauss-seidel-20ms, set: [time.window=0.02]}
  - {name: gauss-seidel-40ms, set: [time.window=0.04]}
  - {name: gauss-seidel-80ms, set: [time.window=0.08]}
  - {name: jacobi-20ms, set: [time.window=0.02, coupling.scheme=jacobi]}
  - {name: gs-cloud-first-20ms, set: [time.window=0.02, "coupling.order=[terrain,atmosphere,stream,cloud,spray,measures]"]}
  - {name: implicit-20ms, set: [time.window=0.02, coupling.scheme=implicit, coupling.tolerance=1e-3,
                                coupling.max_iterations=4]}
compare:
  measures: [measures.visible_mass, measures.soaring_height, measures.crest_transport, measures.beyond_crest_share]
  absolute: [measures.beyond_crest_share]
  field: cloud.cloud_density
