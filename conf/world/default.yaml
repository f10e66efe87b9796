# The simulated world (sim.config.WorldConfig). Units: metres, seconds, degrees.
camera:
  resolution: 224      # square images, as in the paper
  fov_deg: 90.0
  height_m: 1.5
  near_m: 0.05
  far_m: 20.0
  renderer: tiny       # tiny = pybullet TinyRenderer (CPU); egl = hardware OpenGL (GPU)
  shadows: false
agent:
  radius_m: 0.2
  height_m: 1.5
  start_horizon_deg: 30.0
actions:
  move_m: 0.25
  look_deg: 30.0
  horizon_min_deg: -30.0
  horizon_max_deg: 60.0
  reach_m: 1.25
  min_visible_pixels: 1
  push_mode: mass_scaled   # mass_scaled: force = push_force_n * mass (public code); force: literal newtons (paper text)
  push_force_n: 100.0
  push_duration_s: 0.02
physics:
  timestep_s: 0.016666666666666666
  solver_iterations: 10
  settle_max_s: 3.0
  settle_check_every: 4
  rest_linear_mps: 0.02
  rest_angular_rps: 0.1
  escape_margin_m: 0.05
  floor_sink_m: 0.005      # lowest point below the floor that rolls a push back
  penetration_m: 0.01      # interpenetration depth that rolls a push back
  sleeping: true
grid_m: 0.25
