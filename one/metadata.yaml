rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    catenary_sim.run_id: b677a4378c99a877
    catenary_sim.scenario: "# The seed paper's case: simple catenary of the TGV (\"\
      Dynamic Analysis of Current Collection System in High\n# Speed Train\", docs/DESIGN.md
      §2), Fig. 1, 2 and 7: l = 63 m, T = 1000 kgf, rho = 0.988 kg/m, P0 = 5.5 kgf.\n\
      # The paper gives one tension and one linear mass; they are used for both wires.
      What the paper does not\n# give is marked \"assumed\" and chosen as stated.\n\
      name: seed_tgv\ndescription: Seed paper's TGV simple catenary (l = 63 m, T =
      1000 kgf, rho = 0.988 kg/m, P0 = 5.5 kgf)\n\nline:\n  spans: 5             \
      \          # assumed: enough spans that the central one is free of end effects\n\
      \  span_length: 63 m              # paper, Fig. 1\n  system_height: 1.4 m  \
      \         # assumed: the usual encumbrance of French high-speed simple catenaries\n\
      \  contact_wire_presag: 0 m       # assumed: the paper's model has no presag
      (its conclusion asks for it)\n  analysis_spans: [3, 3]         # the central
      span\n  anchors: pinned                # paper §4.1: string wires, which have
      no rotations to clamp\n\nmodel:\n  wire_element: string          # paper §4.1,
      Eq. 12: wires as strings of lumped masses\n  element_length: 0.125 m       \
      \ # converged (bench/mesh_convergence.py, README): the coarsest mesh with σ
      within 0.5 %\n                                 # and max/min within 1 % of the
      finest; 0.25 m misses (σ -3.27 %, max -3.87 %)\n  mass_matrix: lumped      \
      \      # paper §4.1: lumped masses\n\ncontact_wire:\n  tension: 1000 kgf   \
      \           # paper: T = 1000 (kg), i.e. kilogram-force = 9806.65 N\n  linear_mass:
      0.988 kg/m        # paper\n  bending_stiffness: 0 N*m^2     # paper: \"a string
      which can not sustain compression or moment\"\n\nmessenger_wire:\n  tension:
      1000 kgf              # paper's single value, taken for both wires\n  linear_mass:
      0.988 kg/m        # paper's single value, taken for both wires\n  bending_stiffness:
      0 N*m^2\n\ndroppers:\n  # assumed: 7 droppers, 9 m apart, symmetric about mid-span,
      the first 4.5 m from the support\n  # (the paper gives neither their number
      nor positions)\n  positions_in_span: [4.5, 13.5, 22.5, 31.5, 40.5, 49.5, 58.5]\n\
      \  model: rigid                   # paper §4.1: \"Hanger is a massless rigid
      body\"\n  linear_mass: 0 kg/m            # paper: massless\n  messenger_clamp_mass:
      0 kg\n  contact_clamp_mass: 0 kg\n\n# steady_arms: none (assumed): the paper's
      simple-catenary model hangs the contact wire from droppers only.\n\nmessenger_supports:\n\
      \  stiffness: rigid               # assumed\n\ndamping:                    \
      \     # paper: \"Damping is a viscous type\", no values given\n  rayleigh_alpha:
      0.0125 1/s     # assumed, as pantocat\n  rayleigh_beta: 1.0e-4 s        # assumed,
      as pantocat\n\npantograph:                      # paper Eq. 13: a single mass
      with lift force P0\n  masses: [10 kg]                # assumed: the paper gives
      no pantograph mass\n  stiffnesses: [0 N/m]           # Eq. 13 has no suspension\n\
      \  dampings: [0 N*s/m]\n  static_uplift:\n    constant: 5.5 kgf            #
      paper: P0 = 5.5 (kg), kilogram-force = 53.94 N\n  contact_stiffness: 50 kN/m\
      \     # field practice (docs/DESIGN.md §2); the paper couples the head kinematically\n\
      \ntrain:\n  speed: 250 km/h                # assumed: v/c = 0.70 for c = sqrt(T/rho)
      = 358 km/h\n  pantographs: 1\n\nsafety:\n  # assumed: rig-protection limits,
      not from a standard or the source. A breach stops the run with a safe\n  # hold
      (the catenary checks every exchange step, raw values, no filter). The shipped
      runs stay below about\n  # 440 N, 78 mm and 2.6 m/s (3.8 m/s at a trailing pantograph
      of the Fig. 8 Euler run).\n  max_contact_force: 600 N\n  max_uplift: 150 mm\
      \             # |contact-wire height| at a contact point, from its height at
      the supports\n  max_uplift_rate: 5 m/s         # |rate of that height| as the
      contact point moves on\n"
    catenary_sim.settings: '{"speed": 69.44444444444444, "pantographs": 1, "spacing":
      0.0, "stepper": "central-difference", "exchange_step": 0.001, "catenary_time_step":
      null, "contact": "penalty", "modal_fmax": 100.0, "start": 0.0, "end": null,
      "safety_limits": true, "max_misses": null, "bag_writer": "process", "pin_cpus":
      null, "busy_wait": null}'
  duration:
    nanoseconds: 2722000000
  files:
  - duration:
      nanoseconds: 2722000000
    message_count: 11054
    path: one.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 11054
  relative_file_paths:
  - one.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 2722
    topic_metadata:
      name: /pantograph_0/uplift
      offered_qos_profiles: []
      serialization_format: cdr
      type: catenary_msgs/msg/Uplift
      type_description_hash: 
        RIHS01_ef6fe85d2d797beb2a539f2ec589d45f6735552c966365b8b86a39c80041d0f4
  - message_count: 2722
    topic_metadata:
      name: /clock
      offered_qos_profiles: []
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 2722
    topic_metadata:
      name: /pantograph_0/contact_force
      offered_qos_profiles: []
      serialization_format: cdr
      type: catenary_msgs/msg/ContactForce
      type_description_hash: 
        RIHS01_1fe630cc503edb43903200b1e3a656a14c4e4d64d13753479127a7f0a949cfae
  - message_count: 2722
    topic_metadata:
      name: /catenary/supports
      offered_qos_profiles: []
      serialization_format: cdr
      type: catenary_msgs/msg/CatenaryState
      type_description_hash: 
        RIHS01_f412fcda1cd746e8e9ca88dae1dbbc1032f4b3439b7fe03fbce3bf12cdf13034
  - message_count: 137
    topic_metadata:
      name: /catenary/state
      offered_qos_profiles: []
      serialization_format: cdr
      type: catenary_msgs/msg/CatenaryState
      type_description_hash: 
        RIHS01_f412fcda1cd746e8e9ca88dae1dbbc1032f4b3439b7fe03fbce3bf12cdf13034
  - message_count: 29
    topic_metadata:
      name: /catenary/lockstep
      offered_qos_profiles: []
      serialization_format: cdr
      type: catenary_msgs/msg/LockstepStatus
      type_description_hash: 
        RIHS01_8f8026f33aedb5a18e8bfefdd97d5aa57c8489cf701e01fb18336c70ea06dac8
  version: 9
