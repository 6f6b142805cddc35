# x axis of the paper's XY table: Table 1 (eq. 2) and Sec. 3.3 (eq. 1), converted to SI
# as paper/NOTES.md 5.1 explains: forces /1000 (the paper's "N" is kg mm/s^2 = mN),
# velocities (b_i, c_i, v0) /1000 (mm/s -> m/s); viscous terms and mass unchanged.
/**:
  ros__parameters:
    x:
      mass: 57.65              # kg, m_x (Sec. 3.2)
      friction:
        model: gaussian
        conventional:          # eq. (1), Sec. 3.3: a0 = a1 = 1255.38, a2 = 105.04
          coulomb: 1.25538
          static: 1.25538
          viscous: 105.04
          stribeck_velocity: 0.0
          stribeck_exponent: 2.0
        gaussian:              # eq. (2), Table 1
          positive:
            coulomb: 0.7686
            viscous: 102.48
            height: [0.5174, 0.5093, 1.9959]
            center: [0.00176, 0.00580, 0.01066]
            width: [0.00309, 0.00182, 0.00187]
          negative:
            coulomb: -0.7686
            viscous: 102.4
            height: [-0.3782, -0.5475, -4.472]
            center: [-0.00216, -0.00591, -0.0139]
            width: [0.00226, 0.00176, 0.00365]
      drive:                   # CiA 402 servo drive (plant backend cia402); not from the paper
        node_id: 1
        counts_per_metre: 40000000.0   # 0.025 um per encoder increment (Sec. 3.1)
        rated_torque: 1.27             # N m, a 400 W servo motor (0x6076 = 1270 mN m)
        newtons_per_permille: 0.79796  # N per 1/1000 rated torque: 1.27e-3 N m x 2 pi / 10 mm lead
        following_error_limit: 0.001   # m: quick stop beyond 1 mm from the reference
