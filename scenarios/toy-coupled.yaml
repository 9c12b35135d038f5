# Two linear ODEs split across two components, dx/dt = a x + b y and dy/dt = c x + d y:
# the exact solution is known, so the coupling error of each scheme can be measured.
schema_version: 1
name: toy-coupled
seed: 0
time: {end: 2.0, window: 0.05}
coupling: {scheme: gauss-seidel, order: [left, right]}
output: {every: 0.1}
components:
  left:  {kind: toy, impl: linear-ode, params: {a: -1.0, b: 0.5, x0: 1.0}}
  right: {kind: toy, impl: linear-ode, params: {a: -0.5, b: -1.0, x0: 0.0}}
connections:
  - {from: right.x, to: left.u}
  - {from: left.x, to: right.u}
