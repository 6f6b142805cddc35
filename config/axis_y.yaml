# y axis of the paper's XY table: Table 1 (eq. 2) and Sec. 3.3 (eq. 1), converted to SI
# as paper/NOTES.md 5.1 explains: forces /1000 (the paper's "N" is kg mm/s^2 = mN),
# velocities (b_i, c_i, v0) /1000 (mm/s -> m/s); viscous terms and mass unchanged.
/**:
  ros__parameters:
    y:
      mass: 58.93              # kg, m_y (Sec. 3.2)
      friction:
        model: gaussian
        conventional:          # eq. (1), Sec. 3.3: a0 = a1 = 1066.05, a2 = 138.86
          coulomb: 1.06605
          static: 1.06605
          viscous: 138.86
          stribeck_velocity: 0.0
          stribeck_exponent: 2.0
        gaussian:              # eq. (2), Table 1
          positive:
            coulomb: 0.6405
            viscous: 140.9
            height: [0.518, 0.852, 1.0591]
            center: [0.00176, 0.00587, 0.0102]
            width: [0.00198, 0.00273, 0.00174]
          negative:
            coulomb: -0.6405
            viscous: 140.9
            height: [-0.37134, -0.2361, -0.35497]
            center: [-0.00196, -0.0058, -0.00931]
            width: [0.00299, 0.00122, 0.00047]
      drive:                   # CiA 402 servo drive (plant backend cia402); not from the paper
        node_id: 2
        counts_per_metre: 40000000.0   # 0.025 um per encoder increment (Sec. 3.1)
        rated_torque: 1.27             # N m, a 400 W servo motor (0x6076 = 1270 mN m)
        newtons_per_permille: 0.79796  # N per 1/1000 rated torque: 1.27e-3 N m x 2 pi / 10 mm lead
        following_error_limit: 0.001   # m: quick stop beyond 1 mm from the reference
