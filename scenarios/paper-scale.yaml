# The paper's sizes (section 6): 262,144 stream and 262,144 spray particles, an 80^3 cloud grid,
# 15 s of simulated time in 2 ms steps, alpha_sur 0.79, alpha_iso 0.45, beta 500.
# The stream is 0.2 m parcels (r_e 0.44 m, one SPH substep per 2 ms step at c = 30 m/s) in a 30 m
# wide, 466 m3/s sheet, so that one fall time (4.5 s) holds the 262,144 of the cap; it starts in
# steady state (prefill). About 0.23 s per 2 ms step on 2 cores once both particle sets are full
# (15 Dec 2026, `kegon bench scene scenarios/paper-scale.yaml --steps 12 --warmup 300`): about 30 min for 15 s.
extends: kegon-falls.yaml
name: paper-scale
time: {end: 15.0, window: 0.002}
output: {every: 0.5}
components:
  stream:
    params: {spacing: 0.2, flow_rate: 466.0, lip_width: 30.0, max_particles: 262144, prefill: true,
             alpha_sur: 0.79, alpha_iso: 0.45}
  spray:
    params: {droplets_per_particle: 32, max_particles: 262144}
  cloud:
    params: {grid: [80, 80, 80], beta: 500.0}
