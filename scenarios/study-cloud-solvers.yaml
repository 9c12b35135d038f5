# Speed against accuracy of the cloud solver: grid, pressure solver and tolerance, advection.
# 5 s of the default scene; errors of the final cloud measures and of the cloud density field.
study_version: 1
name: cloud-solvers
base: kegon-falls.yaml
set: [time.end=5.0, output.every=5.0, output.rerun=false]
reference:
  name: 64x44x54-mgpcg-1e-8-maccormack
  set: ["components.cloud.params.grid=[64,44,54]", components.cloud.params.pressure_tolerance=1e-8,
        components.cloud.params.advection=maccormack]
settings:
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
  measures: [measures.cloud_mass, measures.soaring_height, measures.spreading_share]
  field: cloud.cloud_density
