# PantoCat benchmark catenary and pantograph.
# Source: S. Bruni et al., "The results of the pantograph-catenary interaction benchmark",
# Vehicle System Dynamics 53(3), 2015, as summarised in docs/DESIGN.md §9.
# Values marked "assumed" are not confirmed from the primary source: results' sensitivity to them matters.
# Units: any value may be a bare SI number or a string "<number> <unit>"; the loader converts to SI.
name: pantocat
description: PantoCat benchmark, 20 spans of 55 m, 3-mass pantograph (Bruni et al. 2015)

line:
  spans: 20                      # Bruni 2015: 20 spans
  span_length: 55 m              # Bruni 2015
  system_height: 1.2 m           # Bruni 2015
  contact_wire_presag: 55 mm     # Bruni 2015: at mid-span, parabolic between the end droppers
  analysis_spans: [10, 11]       # the central two spans, counted from 1 (x = 495-605 m)
  anchors: pinned                # assumed: the benchmark's end condition is not given here; clamped is the other choice

model:
  wire_element: rotation_free    # Euler-Bernoulli beams under tension without rotational DOFs (README "Mesh"):
                                 # within 0.17 % of the Hermite beams (wire_element: beam) on every statistic at
                                 # 0.0625 m, and 16x faster than them for the same accuracy
  element_length: 0.125 m        # converged (bench/mesh_convergence.py, README): the coarsest mesh with σ within 0.5 %
                                 # and max/min within 1 % of the finest (0.0625 m): σ -0.29 %, max -0.11 %, min -0.52 %;
                                 # 0.25 m misses (σ -2.17 %, min +3.29 %). Hermite beams need 0.125 m too, at a
                                 # 0.029 ms step against this element's 0.333 ms on half the DOFs
  mass_matrix: lumped            # lumped (diagonal) for explicit time stepping

contact_wire:
  tension: 22 kN                 # Bruni 2015
  linear_mass: 1.35 kg/m         # Bruni 2015
  bending_stiffness: 195 N*m^2   # Bruni 2015

messenger_wire:
  tension: 16 kN                 # Bruni 2015
  linear_mass: 1.08 kg/m         # Bruni 2015
  bending_stiffness: 131.7 N*m^2 # Bruni 2015

droppers:
  positions_in_span: [4.5, 10.25, 16.0, 21.75, 27.5, 33.25, 39.0, 44.75, 50.5]   # m, Bruni 2015
  model: elastic
  linear_mass: 0.117 kg/m        # Bruni 2015
  axial_rigidity: 200 kN         # EA, Bruni 2015; stiffness = EA / dropper length
  tension_only: true             # Bruni 2015: droppers slacken in compression
  messenger_clamp_mass: 0.195 kg # Bruni 2015
  contact_clamp_mass: 0.165 kg   # Bruni 2015

steady_arms:
  mass: 1.0 kg                   # assumed
  stiffness: 2673.58 N/m         # assumed

messenger_supports:
  stiffness: 500 kN/m            # assumed

damping:
  rayleigh_alpha: 0.0125 1/s     # assumed
  rayleigh_beta: 1.0e-4 s        # assumed

pantograph:
  # Head first. Masses and stiffnesses from Bruni 2015; their ordering is assumed (the physically sound
  # reading): head 7.5 kg on 7000 N/m to a 9.0 kg frame, frame on 15500 N/m to a 6.0 kg lower frame,
  # lower frame on 160 N/m to the roof. Where the static uplift acts (the lowest mass, in that reading)
  # does not enter the model: a constant force only sets the static equilibrium, about which it moves.
  masses: [7.5 kg, 9.0 kg, 6.0 kg]
  stiffnesses: [7000 N/m, 15500 N/m, 160 N/m]
  dampings: [0 N*s/m, 0 N*s/m, 100 N*s/m]      # assumed
  static_uplift:                 # Bruni 2015: F0 = 0.00097 v^2 + 70 N, v in km/h
    constant: 70 N
    quadratic: 0.00097 N/(km/h)^2
  contact_stiffness: 50 kN/m     # Bruni 2015: penalty contact

train:
  speed: 320 km/h                # Bruni 2015 runs 275 and 320 km/h
  pantographs: 1

safety:
  # assumed: rig-protection limits, not from a standard or the source. A breach stops the run with a safe
  # hold (the catenary checks every exchange step, raw values, no filter). The shipped runs stay below about
  # 440 N, 78 mm and 2.6 m/s (3.8 m/s at a trailing pantograph of the Fig. 8 Euler run).
  max_contact_force: 600 N
  max_uplift: 150 mm             # |contact-wire height| at a contact point, from its height at the supports
  max_uplift_rate: 5 m/s         # |rate of that height| as the contact point moves on
