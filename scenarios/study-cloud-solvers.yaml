# Speed against accuracy of the cloud solver: pressure solver and tolerance, advection, grid.
# 6 s of the default scene; errors of the final cloud measures and of the cloud density field
# against MacCormack with the pressure converged to 1e-8 on the default grid. Other grids are not
# the same cloud: eq 20 (D_c = beta n per voxel) ties the cloud density to the voxel volume, so
# their error includes that change of definition (see the README).
study_version: 1
name: cloud-solvers
base: kegon-falls.yaml
set: [time.end=6.0, output.every=6.0, output.rerun=false]
reference:
  name: 48x32x40-mgpcg-1e-8-maccormack
  set: [components.cloud.params.pressure_tolerance=1e-8, components.cloud.params.advection=maccormack]
settings:
  - {name: 48x32x40-mgpcg-1e-8-maccormack-seed1, set: [components.cloud.params.pressure_tolerance=1e-8, components.cloud.params.advection=maccormack, seed=1]}  # the reference with another seed: the noise floor
  - {name: 32x22x26-mgpcg-1e-5, set: ["components.cloud.params.grid=[32,22,26]"]}
  - {name: 48x32x40-mgpcg-1e-5, set: []}
  - {name: 48x32x40-mgpcg-1e-3, set: [components.cloud.params.pressure_tolerance=1e-3]}
  - {name: 48x32x40-cg-1e-5, set: [components.cloud.params.pressure_solver=cg]}
  - {name: 48x32x40-sor-1e-5, set: [components.cloud.params.pressure_solver=sor]}
  - {name: 48x32x40-jacobi-50, set: [components.cloud.params.pressure_solver=jacobi,
                                     components.cloud.params.pressure_max_iterations=50]}
  - {name: 48x32x40-maccormack, set: [components.cloud.params.advection=maccormack]}
  - {name: 64x44x54-mgpcg-1e-5, set: ["components.cloud.params.grid=[64,44,54]"]}
compare:
  measures: [measures.visible_mass, measures.soaring_height, measures.crest_transport, measures.beyond_crest_share]
  absolute: [measures.beyond_crest_share]
  field: cloud.cloud_density
