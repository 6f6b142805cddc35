# truth for the spot check: shipped x 0.9
/**:
  ros__parameters:
    x:
      mass: 57.65
      friction:
        model: gaussian
        conventional: {coulomb: 1.129842, static: 1.129842, viscous: 94.536, stribeck_velocity: 0.0,
          stribeck_exponent: 2.0}
        gaussian:
          positive:
            coulomb: 0.69174
            viscous: 92.232
            height: [0.46565999999999996, 0.45837, 1.79631]
            center: [0.00176, 0.0058, 0.01066]
            width: [0.00309, 0.00182, 0.00187]
          negative:
            coulomb: -0.69174
            viscous: 92.16000000000001
            height: [-0.34038, -0.49275, -4.024800000000001]
            center: [-0.00216, -0.00591, -0.0139]
            width: [0.00226, 0.00176, 0.00365]
      drive: {node_id: 1, counts_per_metre: 40000000.0, rated_torque: 1.27, newtons_per_permille: 0.79796,
        following_error_limit: 0.001}
